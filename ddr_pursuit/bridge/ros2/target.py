"""The ROS 2 target source: the evader from ``geometry_msgs/PointStamped`` (or ``PoseStamped``), the robot's pose
from ``nav_msgs/Odometry``.

Frames (REP 105): the target arrives either in the robot's frame
(``base_frame``, default ``base_link``: what a camera or lidar tracker
publishes) or in the world frame (``world_frame``, default ``odom``) the
odometry is expressed in. With odometry, a robot-frame target is moved into
the world frame with the latest pose; without odometry (no ``odom_topic``) the
robot is the origin of its own frame at every sample (pose ``(0, 0, 0)``),
which only the capture game can play (its policy needs the relative position
alone). A sample in any other frame is rejected and counted: there is no tf
here to look a transform up in.

Stamps are the header's, on the loop clock (:class:`bridge.ros2.stamp.StampClock`);
a target or pose stamped more than ``timeout_s`` ahead of now (``future_stamp``)
or behind it (``stale``) is refused (:func:`bridge.ros2.stamp.age_reason`), so a
sample stamped a day ahead cannot make every later genuine one "reordered". Every
target passes :class:`bridge.ros2.gate.JumpGate` (in the frame it is put in, with the
robot's own motion allowed for when it was measured in the robot's frame). Every
refusal is counted by reason (:class:`bridge.target.reasons.Rejections`: targets in
``rejected``, odometry in ``odometry_rejected``), the first few logged at debug.
Nothing here raises on any received sample.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from ddr_pursuit.bridge.target.reasons import Rejections
from ddr_pursuit.controller.clock_offset import ClockOffset
from ddr_pursuit.controller.errors import ParameterError

from .gate import JumpGate
from .node import Ros2Node
from .qos import check_frame, check_topic
from .stamp import StampClock, age_reason
from .types import Odometry, PointStamped, PoseStamped

__all__ = ["TargetSource", "TARGET_TYPES", "yaw_of"]

#: target message name -> IDL struct (``--ros2-target-type``)
TARGET_TYPES = {"point": PointStamped, "pose": PoseStamped}
#: samples taken per reader per tick (more queue up in the reader's history, newest kept)
_TAKE = 16

#: a controller box's put(x [m], y [m], heading [rad], stamp [ns])
_Put = Callable[[float, float, float, int], None]


def _unbound(x: float, y: float, th: float, t_ns: int) -> None:
    """The boxes before :meth:`TargetSource.bind`: a sample then is a wiring error, said as such."""
    raise RuntimeError("TargetSource.poll before bind(controller)")


def yaw_of(q) -> float:
    """Yaw [rad] (rotation about z, CCW) of quaternion ``q`` (x, y, z, w)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class TargetSource:
    """Readers of the target (and odometry) topics that feed the controller's pose and evader boxes.

    Parameters
    ----------
    node : Ros2Node
    target_topic : str
        ROS 2 topic of the target (``/target``).
    target_type : str
        ``point`` (PointStamped) or ``pose`` (PoseStamped: its position is used).
    odom_topic : str or None
        ROS 2 topic of the robot's odometry (``/odom``); None: robot-frame targets only.
    base_frame, world_frame : str
        Frame ids of the robot and of the world the odometry is in.
    target_qos, odom_qos : str
        ROS 2 QoS profiles (``sensor_data`` takes both reliable and best-effort publishers).
    gate : JumpGate
        The plausibility gate (positions in the world frame with odometry, the robot's frame without).
    clock : StampClock
    timeout_s : float
        A target or pose older than this [s] is not :meth:`fresh`.
    """

    def __init__(self, node: Ros2Node, *, target_topic: str = "/target", target_type: str = "point",
                 odom_topic: str | None = "/odom", base_frame: str = "base_link", world_frame: str = "odom",
                 target_qos: str = "sensor_data", odom_qos: str = "sensor_data", gate: JumpGate,
                 clock: StampClock, timeout_s: float = 0.5) -> None:
        try:
            self.cls = TARGET_TYPES[target_type]
        except KeyError:
            raise ParameterError(f"target_type={target_type!r}: one of {', '.join(TARGET_TYPES)}") from None
        self.target_topic = check_topic(target_topic)
        self.odom_topic = check_topic(odom_topic) if odom_topic else None
        self.base_frame, self.world_frame = check_frame(base_frame), check_frame(world_frame)
        if self.base_frame == self.world_frame:
            raise ParameterError(f"base_frame = world_frame = {base_frame!r}: must differ")
        if not (math.isfinite(timeout_s) and timeout_s > 0.0):
            raise ParameterError(f"timeout_s={timeout_s!r}: must be > 0 s")
        self.gate, self.clock = gate, clock
        self.timeout_ns = int(timeout_s * 1e9)
        self._target = node.reader(self.target_topic, self.cls, target_qos)
        self._odom = node.reader(self.odom_topic, Odometry, odom_qos) if self.odom_topic else None
        self.pose = (math.nan, math.nan, math.nan)
        self.pose_ns: int | None = None
        self.target_ns: int | None = None
        self.counts = {"targets_in": 0, "odometry_in": 0, "wrong_frame": 0, "odometry_wrong_frame": 0,
                       "odometry_nonfinite": 0, "publisher_gone": 0,
                       "malformed": 0}
        self.rejections = Rejections("ros2 target")
        self.odom_rejections = Rejections("ros2 odometry")
        # header stamps on the system clock, mapped onto ours: the ages are measured (refused ones never get here)
        tmo = self.timeout_ns
        self.target_ages = ClockOffset("ros2 target", shared=True, max_age_ns=tmo, tolerance_ns=tmo)
        self.odometry_ages = ClockOffset("ros2 odometry", shared=True, max_age_ns=tmo, tolerance_ns=tmo)
        self._pose_put: _Put = _unbound
        self._ev_put: _Put = _unbound

    def bind(self, controller) -> None:
        """Configure-time: the controller's pose and evader boxes."""
        self._pose_put = controller.pose_box.put
        self._ev_put = controller.evader_box.put

    # -- per tick -------------------------------------------------------------------------
    def poll(self, now_ns: int) -> None:
        """Take what arrived: odometry first (the pose a robot-frame target is moved with), then targets."""
        if self._odom is not None:
            for s in self._take(self._odom):
                self._on_odometry(s, now_ns)
        for s in self._take(self._target):
            self._on_target(s, now_ns)

    def _take(self, reader) -> list:
        try:
            return reader.take(_TAKE)
        except Exception:  # a sample that does not deserialize (a peer with another type of the same name)
            self.counts["malformed"] += 1
            rej = self.rejections if reader is self._target else self.odom_rejections
            rej.add("undecodable", "a sample that does not deserialize")
            return []

    def _valid(self, s) -> bool:
        # the reader delivers an invalid sample when a writer goes away (instance not alive): a signal, no data
        if getattr(s, "sample_info", None) is not None and not s.sample_info.valid_data:
            self.counts["publisher_gone"] += 1
            return False
        return isinstance(s, (Odometry, PointStamped, PoseStamped))

    def _on_odometry(self, s, now_ns: int) -> None:
        if not self._valid(s):
            return
        self.counts["odometry_in"] += 1
        rej = self.odom_rejections
        if s.header.frame_id != self.world_frame:
            self.counts["odometry_wrong_frame"] += 1
            rej.add("wrong_frame", lambda: f"frame_id {s.header.frame_id!r}: odometry is in {self.world_frame!r}")
            return
        p = s.pose.pose
        x, y, th = p.position.x, p.position.y, yaw_of(p.orientation)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)):
            self.counts["odometry_nonfinite"] += 1
            rej.add("non_finite", lambda: f"x {x!r}, y {y!r}, yaw {th!r}")
            return
        st = s.header.stamp
        t = self.clock.to_loop(st.sec, st.nanosec, now_ns)
        why = age_reason(t, now_ns, self.timeout_ns)
        if why is not None:
            rej.add(why, lambda: f"stamp {st.sec}.{st.nanosec:09d}: {(now_ns - t) * 1e-9:.6g} s old")
            return
        if self.pose_ns is not None and t <= self.pose_ns:
            rej.add("reordered", "not newer than the pose we have")
            return
        self.pose, self.pose_ns = (x, y, th), t
        if self.clock.stamped(st.sec, st.nanosec):
            self.odometry_ages.observe(t, now_ns)
        self._pose_put(x, y, th, t)

    def _on_target(self, s, now_ns: int) -> None:
        if not self._valid(s):
            return
        self.counts["targets_in"] += 1
        p = s.point if self.cls is PointStamped else s.pose.position
        frame = s.header.frame_id
        st = s.header.stamp
        t = self.clock.to_loop(st.sec, st.nanosec, now_ns)
        x, y = p.x, p.y
        robot_range = None
        if frame == self.base_frame:
            robot_range = math.hypot(x, y)
            if self._odom is not None:
                xp, yp, th = self.pose
                c, sn = math.cos(th), math.sin(th)
                x, y = xp + c * p.x - sn * p.y, yp + sn * p.x + c * p.y  # NaN until the first pose: gated
        elif frame != self.world_frame or self._odom is None:
            self.counts["wrong_frame"] += 1
            self.rejections.add("wrong_frame", lambda: f"frame_id {frame!r}: targets are in {self.base_frame!r}"
                                + ("" if self._odom is None else f" or {self.world_frame!r}"))
            return
        why = age_reason(t, now_ns, self.timeout_ns)
        if why is not None:
            self.rejections.add(why, lambda: f"stamp {st.sec}.{st.nanosec:09d}: {(now_ns - t) * 1e-9:.6g} s old")
            return
        if not self.gate.check(x, y, t, robot_range):
            self.rejections.add(self.gate.last_reason, lambda: f"at x {x!r} m, y {y!r} m")
            return
        self.target_ns = t
        if self.clock.stamped(st.sec, st.nanosec):
            self.target_ages.observe(t, now_ns)
        if self._odom is None:
            self._pose_put(0.0, 0.0, 0.0, t)  # the robot is the origin of its own frame
        self._ev_put(x, y, 0.0, t)

    def fresh(self, now_ns: int) -> bool:
        """True if the last accepted target (and, with odometry, pose) is at most ``timeout_s`` old and not
        from the future by more than that."""
        tmo = self.timeout_ns
        t = self.target_ns
        if t is None or abs(now_ns - t) > tmo:
            return False
        if self._odom is None:
            return True
        p = self.pose_ns
        return p is not None and abs(now_ns - p) <= tmo

    def counters(self) -> dict:
        """Received and rejected samples [-] (with the gate's counters, prefixed ``target_``), and every
        refusal by reason: ``rejected`` (targets), ``odometry_rejected``; the header-stamped samples' ages
        ``ages`` (targets), ``odometry_ages`` (:meth:`controller.clock_offset.ClockOffset.summary`, [s])."""
        out: dict[str, Any] = dict(self.counts)
        out.update({f"target_{k}": v for k, v in self.gate.counters().items()})
        out["rejected"] = self.rejections.as_dict()
        out["odometry_rejected"] = self.odom_rejections.as_dict()
        out["ages"] = self.target_ages.summary()
        if self._odom is not None:
            out["odometry_ages"] = self.odometry_ages.summary()
        return out
