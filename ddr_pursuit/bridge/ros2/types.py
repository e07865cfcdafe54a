"""The ROS 2 messages this package uses, as Cyclone DDS IDL structs under ROS 2's DDS type names.

ROS 2 (rmw_cyclonedds_cpp's ``create_type_name``) names type ``pkg/msg/Name``
``pkg::msg::dds_::Name_`` on the wire and serializes it as plain CDR (XCDR1,
encapsulation ``00 01 00 00`` little-endian); the field order and IDL types
below follow the ``.msg`` definitions of ROS 2 Humble/Jazzy (identical for
these types). ROS ``float64`` is IDL ``double``, ``byte`` an ``octet``,
``string`` an unbounded string, ``float64[36]`` an array. The byte equality
with an independent ROS 2 serializer (``rosbags``) is a test
(``tests/test_ros2_cdr.py``).
"""
# no "from __future__ import annotations": cyclonedds resolves the field types at runtime
from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, byte, float64, int32, sequence, uint32

__all__ = ["Time", "Header", "Point", "Quaternion", "Pose", "Vector3", "Twist", "TwistStamped", "PointStamped", "PoseStamped",
           "PoseWithCovariance", "TwistWithCovariance", "Odometry", "KeyValue", "DiagnosticStatus",
           "DiagnosticArray", "ROS_NAMES", "ros_name", "DIAG_OK", "DIAG_WARN", "DIAG_ERROR", "DIAG_STALE"]

_ZERO36 = (0.0,) * 36


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    """builtin_interfaces/Time: ``sec`` [s] + ``nanosec`` [ns] (0..999 999 999)."""
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    """std_msgs/Header (ROS 2: no ``seq``): ``stamp`` and ``frame_id``."""
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    """geometry_msgs/Point [m]."""
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    """geometry_msgs/Quaternion [-] (the ROS default is the identity, w = 1)."""
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    """geometry_msgs/Pose: ``position`` [m], ``orientation``."""
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    """geometry_msgs/Vector3 (units by use)."""
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    """geometry_msgs/Twist: ``linear`` [m/s], ``angular`` [rad/s] (REP 103: x forward, z up, CCW positive)."""
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class TwistStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    """geometry_msgs/TwistStamped: a Twist in ``header.frame_id`` at ``header.stamp`` (what Jazzy's
    ``diff_drive_controller`` takes on ``~/cmd_vel``)."""
    header: Header = field(default_factory=Header)
    twist: Twist = field(default_factory=Twist)


@dataclass
class PointStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PointStamped_"):
    """geometry_msgs/PointStamped: a point [m] in ``header.frame_id`` at ``header.stamp``."""
    header: Header = field(default_factory=Header)
    point: Point = field(default_factory=Point)


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    """geometry_msgs/PoseStamped: a pose in ``header.frame_id`` at ``header.stamp``."""
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    """geometry_msgs/PoseWithCovariance: ``pose`` and its 6x6 row-major ``covariance``."""
    pose: Pose = field(default_factory=Pose)
    covariance: array[float64, 36] = field(default_factory=lambda: list(_ZERO36))


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    """geometry_msgs/TwistWithCovariance: ``twist`` and its 6x6 row-major ``covariance``."""
    twist: Twist = field(default_factory=Twist)
    covariance: array[float64, 36] = field(default_factory=lambda: list(_ZERO36))


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    """nav_msgs/Odometry: pose in ``header.frame_id`` (odom), twist in ``child_frame_id`` (base_link)."""
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    """diagnostic_msgs/KeyValue."""
    key: str = ""
    value: str = ""


#: diagnostic_msgs/DiagnosticStatus levels
DIAG_OK, DIAG_WARN, DIAG_ERROR, DIAG_STALE = 0, 1, 2, 3


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    """diagnostic_msgs/DiagnosticStatus (``level`` one of the ``DIAG_*`` values)."""
    level: byte = DIAG_OK
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: sequence[KeyValue] = field(default_factory=list)


@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    """diagnostic_msgs/DiagnosticArray."""
    header: Header = field(default_factory=Header)
    status: sequence[DiagnosticStatus] = field(default_factory=list)


#: IDL struct -> its ROS 2 interface name (``pkg/msg/Name``), for messages and docs
ROS_NAMES = {cls: cls.__idl_typename__.replace("::dds_::", "/").replace("::", "/")[:-1]
             for cls in (Time, Header, Point, Quaternion, Pose, Vector3, Twist, TwistStamped, PointStamped, PoseStamped,
                         PoseWithCovariance, TwistWithCovariance, Odometry, KeyValue, DiagnosticStatus,
                         DiagnosticArray)}


def ros_name(cls) -> str:
    """The ROS 2 interface name of IDL struct ``cls`` (e.g. ``geometry_msgs/msg/Twist``)."""
    return ROS_NAMES[cls]
