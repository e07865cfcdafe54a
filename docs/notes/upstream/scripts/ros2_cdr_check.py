from dataclasses import dataclass

import numpy as np
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, byte, float64, int32, sequence, uint32
from rosbags.typesys import Stores, get_typestore

ts = get_typestore(Stores.ROS2_HUMBLE)

@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32
@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str
@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64
@dataclass
class PointStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PointStamped_"):
    header: Header
    point: Point
@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64
@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion
@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header
    pose: Pose
@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64
@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3
    angular: Vector3
@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose
    covariance: array[float64, 36]
@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist
    covariance: array[float64, 36]
@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header
    child_frame_id: str
    pose: PoseWithCovariance
    twist: TwistWithCovariance
@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str
    value: str
@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: byte   # ROS 'byte' -> IDL octet
    name: str
    message: str
    hardware_id: str
    values: sequence[KeyValue]
@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header
    status: sequence[DiagnosticStatus]

T = ts.types
def rt(sec, ns): return T['builtin_interfaces/msg/Time'](sec=sec, nanosec=ns)
def rh(fid): return T['std_msgs/msg/Header'](stamp=rt(12, 345), frame_id=fid)
h = Header(Time(12, 345), 'base_link')
cases = []
cases.append(('geometry_msgs/msg/PointStamped', PointStamped(h, Point(1.5, -2.0, 0.0)),
  T['geometry_msgs/msg/PointStamped'](header=rh('base_link'), point=T['geometry_msgs/msg/Point'](x=1.5,y=-2.0,z=0.0))))
q = (0.0,0.0,0.3826834323650898,0.9238795325112867)
cases.append(('geometry_msgs/msg/PoseStamped', PoseStamped(Header(Time(12,345),'odd'), Pose(Point(1,2,3), Quaternion(*q))),
  T['geometry_msgs/msg/PoseStamped'](header=rh('odd'), pose=T['geometry_msgs/msg/Pose'](position=T['geometry_msgs/msg/Point'](x=1.,y=2.,z=3.), orientation=T['geometry_msgs/msg/Quaternion'](x=q[0],y=q[1],z=q[2],w=q[3])))))
cov = [float(i) for i in range(36)]
V = T['geometry_msgs/msg/Vector3']
cases.append(('nav_msgs/msg/Odometry', Odometry(Header(Time(12,345),'odom'), 'base_link', PoseWithCovariance(Pose(Point(1,2,0), Quaternion(*q)), cov), TwistWithCovariance(Twist(Vector3(0.3,0,0), Vector3(0,0,0.1)), cov)),
  T['nav_msgs/msg/Odometry'](header=rh('odom'), child_frame_id='base_link',
     pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=T['geometry_msgs/msg/Pose'](position=T['geometry_msgs/msg/Point'](x=1.,y=2.,z=0.), orientation=T['geometry_msgs/msg/Quaternion'](x=q[0],y=q[1],z=q[2],w=q[3])), covariance=np.array(cov)),
     twist=T['geometry_msgs/msg/TwistWithCovariance'](twist=T['geometry_msgs/msg/Twist'](linear=V(x=0.3,y=0.,z=0.), angular=V(x=0.,y=0.,z=0.1)), covariance=np.array(cov)))))
DS = T['diagnostic_msgs/msg/DiagnosticStatus']
KV = T['diagnostic_msgs/msg/KeyValue']
cases.append(('diagnostic_msgs/msg/DiagnosticArray',
  DiagnosticArray(Header(Time(12,345),''), [DiagnosticStatus(1, 'ddr_pursuit', 'pursuing', 'r1', [KeyValue('mode','pursue'), KeyValue('distance','1.234')])]),
  T['diagnostic_msgs/msg/DiagnosticArray'](header=rh(''), status=[DS(level=1, name='ddr_pursuit', message='pursuing', hardware_id='r1', values=[KV(key='mode',value='pursue'), KV(key='distance',value='1.234')])])))
for name, c, r in cases:
    b1 = bytes(c.serialize())
    b2 = bytes(ts.serialize_cdr(r, name))
    print(name, len(b1), len(b2), 'EQUAL' if b1==b2 else 'DIFF')
    if b1 != b2:
        print(' cdds', b1.hex())
        print(' rosb', b2.hex())
print('PointStamped bytes', bytes(cases[0][1].serialize()).hex())
print(DS.__dataclass_fields__['level'].type if hasattr(DS,'__dataclass_fields__') else '')
print(ts.get_msgdef('diagnostic_msgs/msg/DiagnosticStatus') if hasattr(ts,'get_msgdef') else '')
print('v2 Twist', bytes(Twist(Vector3(0.5,0,0),Vector3(0,0,-0.25)).serialize(use_version_2=True)).hex())
print('v2 PointStamped', bytes(cases[0][1].serialize(use_version_2=True)).hex())
