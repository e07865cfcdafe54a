"""Typed options of one ``ddr-pursuit run`` (what the CLI parsed; nothing here parses text)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .scenario import Scenario

__all__ = ["RunOptions", "CanOptions", "MavlinkOptions", "Ros2Options", "TargetOptions", "WheelMap", "LiveOptions",
           "ON_CAPTURE"]

#: what a run does after a capture (``RunOptions.on_capture``)
ON_CAPTURE = ("end", "hold", "next")


@dataclass(frozen=True)
class WheelMap:
    """Wheel <-> motor: motor rate = wheel rate x ``gear`` [-] x direction (``left``, ``right``: +1 or -1).

    A mirrored motor (direction -1) turns its wheel forward on a negative command;
    the CAN transport commands and reads the drives through this map."""

    gear: float = 1.0
    left: int = 1
    right: int = 1

    def __post_init__(self) -> None:
        if not (isinstance(self.gear, (int, float)) and 0.0 < self.gear < float("inf")):
            raise ValueError(f"gear={self.gear!r}: must be finite and > 0")
        for name in ("left", "right"):
            if getattr(self, name) not in (1, -1):
                raise ValueError(f"direction {name}={getattr(self, name)!r}: must be +1 or -1")

    def to_motor(self, left: float, right: float) -> tuple[float, float]:
        """Wheel rates or angles [rad/s or rad] -> the motors'."""
        g = self.gear
        return left * g * self.left, right * g * self.right

    def to_wheel(self, left: float, right: float) -> tuple[float, float]:
        """Motor rates or angles [rad/s or rad] -> the wheels'."""
        g = self.gear
        return left / g * self.left, right / g * self.right


@dataclass(frozen=True)
class TargetOptions:
    """Where the target comes from on transports without their own (CAN, plant): ``source`` a name in
    ``ddr_pursuit.runtime.targets.TARGETS`` (``sim`` the scenario's evader, ``udp`` datagrams); udp: listen on
    ``host``:``port``, a target older than ``timeout_s`` [s] is stale, the gate allows ``gate_margin`` x
    the evader's top speed [-] plus ``gate_slack_m`` [m], x/y datagrams must name ``world_frame``, only from
    the addresses of ``udp_allow`` (comma-separated IPv4 addresses/networks; default this machine only),
    signed with the key in ``udp_key_file`` when one is named ("" none; the path only: the key is never
    kept in the options, the record or a log).
    mavlink: listen on ``mavlink_url`` for system ``mavlink_sysid``'s position (from ``mavlink_allow``'s
    addresses on a UDP link; signed with ``mavlink_key_file``'s key when one is named), placed about the origin
    ``origin_lat``/``origin_lon`` [deg] (0, 0: system ``origin_sysid``'s GPS_GLOBAL_ORIGIN) with the world
    frame's +x pointing ``origin_heading_deg`` [deg clockwise from north]. python: ``feed`` a
    :class:`bridge.target.feed.TargetFeed` (only from Python: ``ddr_pursuit.runtime.background``)."""

    source: str = "sim"
    host: str = "127.0.0.1"
    port: int = 47800
    timeout_s: float = 0.5
    gate_margin: float = 1.5
    gate_slack_m: float = 0.1
    world_frame: str = "odom"
    udp_allow: str = "127.0.0.0/8"
    udp_key_file: str = ""
    mavlink_url: str = "udpin:127.0.0.1:14560"
    mavlink_sysid: int = 2
    mavlink_allow: str = "127.0.0.0/8"
    mavlink_key_file: str = ""
    origin_lat: float = 0.0
    origin_lon: float = 0.0
    origin_sysid: int = 1
    origin_heading_deg: float = 90.0
    feed: object = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class CanOptions:
    """CAN transport: ``bus`` "iface:channel"; ``drive`` profile name (``bridge.can.drive.DRIVES``);
    ``nodes`` (left, right) or None for the profile's default; ``bitrate`` [bit/s] of the load
    figure; ``arm_timeout_s`` [s]; ``drop_rate`` seeded fraction of frames the SIL drive side
    loses [-]; ``sync_timeout_s`` [s] lockstep wait for the other side's frames;
    ``allow_no_drive_stop``: arm a drive whose own stop (the ODrive watchdog) is not verified."""

    bus: str = "virtual:ddr-sil"
    drive: str = "odrive"
    nodes: tuple[int, int] | None = None
    bitrate: int = 1_000_000
    arm_timeout_s: float = 3.0
    drop_rate: float = 0.0
    sync_timeout_s: float = 5.0
    allow_no_drive_stop: bool = False


@dataclass(frozen=True)
class MavlinkOptions:
    """MAVLink transport: ``url`` (pymavlink); autopilot ``target_sysid``/``target_compid`` and the
    evader's ``evader_sysid`` [-]; ``signing_key_file`` (None: unsigned); ``require_signed_inputs`` (the default with a key) or
    ``allow_unsigned_inputs`` (accept unsigned steering input on a signed link); ``peer`` "HOST:PORT" the
    only address a ``udpin`` link answers (None: the autopilot's, from its heartbeat);
    halts after ``heartbeat_timeout_s`` / ``pose_timeout_s`` [s] without them; ``allow_not_guided``;
    ``connect_timeout_s`` [s] for heartbeat + pose + evader; ``linger_s`` [s] of stop setpoints after
    the stop edge; ``lockstep_wait_s`` [s] per lockstep tick; ``no_stream_requests``: do not send
    SET_MESSAGE_INTERVAL (streams configured on the autopilot); ``evader_local_position``: also take the
    evader's LOCAL_POSITION_NED (only if both vehicles share one EKF origin); ``arm``: switch the vehicle to
    GUIDED and arm it at connect (else a disarmed / not-GUIDED vehicle is refused), within ``arm_timeout_s``
    [s]; ``allow_disarmed``: connect to a disarmed vehicle anyway (bring-up); a halt lasting
    ``halt_limit_s`` [s] ends the run; ``ignore_vehicle_limits``: do not read / clip to WP_SPEED, ATC_*;
    ``origin`` (lat, lon) [deg]: set the EKF origin at connect if the autopilot has none (indoors)."""

    url: str = "udpin:127.0.0.1:14550"
    target_sysid: int = 1
    target_compid: int = 1
    evader_sysid: int = 2
    signing_key_file: str | None = None
    require_signed_inputs: bool = False
    allow_unsigned_inputs: bool = False
    peer: str | None = None
    heartbeat_timeout_s: float = 3.0
    pose_timeout_s: float = 0.5
    allow_not_guided: bool = False
    connect_timeout_s: float = 20.0
    linger_s: float = 0.3
    lockstep_wait_s: float = 2.0
    no_stream_requests: bool = False
    evader_local_position: bool = False
    arm: bool = False
    arm_timeout_s: float = 30.0
    allow_disarmed: bool = False
    halt_limit_s: float = 5.0
    ignore_vehicle_limits: bool = False
    origin: tuple | None = None


@dataclass(frozen=True)
class Ros2Options:
    """ROS 2 transport (DDS, no ROS install): ``domain_id`` (ROS_DOMAIN_ID); the target from
    ``target_topic`` (``target_type`` ``point`` PointStamped or ``pose`` PoseStamped, QoS profile
    ``target_qos``) in ``base_frame`` or ``world_frame``; the pose from ``odom_topic`` (nav_msgs/Odometry
    in ``world_frame``; None: robot-frame targets only); Twist out on ``cmd_vel_topic`` (``cmd_vel_qos``;
    ``cmd_vel_stamped``: TwistStamped in ``base_frame``, as Jazzy's diff_drive_controller takes);
    DiagnosticArray on ``status_topic`` every ``status_period_s`` [s]; a target or pose older than
    ``timeout_s`` [s] stops the robot; ``use_header_stamp`` False stamps on receipt (unsynchronised
    clocks); the jump gate allows ``gate_margin`` x the evader's top speed [-] plus ``gate_slack_m`` [m];
    ``connect_timeout_s`` [s] for the first target and pose."""

    domain_id: int = 0
    target_topic: str = "/target"
    target_type: str = "point"
    target_qos: str = "sensor_data"
    odom_topic: str | None = "/odom"
    base_frame: str = "base_link"
    world_frame: str = "odom"
    cmd_vel_topic: str = "/cmd_vel"
    cmd_vel_qos: str = "default"
    cmd_vel_stamped: bool = False
    status_topic: str = "/diagnostics"
    status_period_s: float = 1.0
    timeout_s: float = 0.5
    use_header_stamp: bool = True
    gate_margin: float = 1.5
    gate_slack_m: float = 0.1
    connect_timeout_s: float = 10.0


@dataclass(frozen=True)
class LiveOptions:
    """The live view's address (``run --foxglove-live``, :mod:`ddr_pursuit.runtime.live_view`): listen on
    ``host`` (default this machine only) at ``port`` (0: the system picks one)."""

    host: str = "127.0.0.1"
    port: int = 8765

    def __post_init__(self) -> None:
        if not (isinstance(self.port, int) and 0 <= self.port <= 65535):
            raise ValueError(f"port={self.port!r}: must be an integer in 0..65535")
        if not (isinstance(self.host, str) and self.host):
            raise ValueError(f"host={self.host!r}: must name an address")


@dataclass(frozen=True)
class RunOptions:
    """One run: ``transport`` name (``ddr_pursuit.runtime.TRANSPORTS``); ``scenario`` name; ``seconds``
    [s] (None: the scenario's duration); ``rate_hz`` control rate [Hz] (None: the transport's
    default); ``lockstep`` simulated time; ``sil`` start the simulated side; ``seed``; ``evader``
    strategy override; ``can`` / ``mavlink`` / ``ros2`` the transport's own options; ``scenario`` may
    also be a :class:`runtime.scenario.Scenario` (a robot file's); ``wheels`` the wheel <-> motor map of
    the CAN drives; ``target`` the target source of CAN and plant runs; ``on_capture`` (``ON_CAPTURE``)
    ``end`` the run, ``hold`` station until the target is farther than ``rearm_distance_m`` [m], or wait
    for the ``next`` target (one that comes after the input was stale); ``record`` the run record's
    ``.mcap`` path ("" none; :mod:`ddr_pursuit.runtime.record_mcap`); ``robot_file`` the robot file's path
    (kept in the record)."""

    transport: str = "can"
    scenario: str | Scenario = "capture-default"
    seconds: float | None = None
    rate_hz: float | None = None
    lockstep: bool = False
    sil: bool = True
    seed: int = 0
    evader: str | None = None
    can: CanOptions = field(default_factory=CanOptions)
    mavlink: MavlinkOptions = field(default_factory=MavlinkOptions)
    ros2: Ros2Options = field(default_factory=Ros2Options)
    wheels: WheelMap = field(default_factory=WheelMap)
    target: TargetOptions = field(default_factory=TargetOptions)
    on_capture: str = "end"
    rearm_distance_m: float = 1.0
    record: str = ""
    robot_file: str | None = None
