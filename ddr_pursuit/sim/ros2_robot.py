"""The simulated side of a ROS 2 SIL run: a robot and an evader that speak ROS 2 topics over DDS.

``python -m ddr_pursuit.sim.ros2_robot --domain N --scenario NAME`` plays what a
ROS 2 robot with ``diff_drive_controller`` and a target tracker would: it takes
``geometry_msgs/Twist`` (or ``TwistStamped``) on ``cmd_vel`` (zero after 0.5 s without one, the
controller's default ``cmd_vel_timeout``), moves the ideal plant
(:class:`sim.plant.DDRPlant`) with it, and publishes ``nav_msgs/Odometry``
(``odom`` -> ``base_link``) and the scenario's evader as
``geometry_msgs/PointStamped`` (or ``PoseStamped``) in the world or the robot's
frame, stamped with the system clock as ROS 2 does, at ``--rate`` on the wall
clock. The world holds still until the first Twist arrives (the controller is
up). On SIGTERM/SIGINT or after ``--seconds`` it prints one JSON line: what it
received (Twists, zero Twists, the last one) and the final distance.
"""
from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time

__all__ = ["SilRobot", "main"]

#: diff_drive_controller's default cmd_vel_timeout [s]
CMD_VEL_TIMEOUT_S = 0.5


class _Box:
    """The one-slot target of :meth:`sim.plant_transport.SimulatedEvader.publish`."""

    def put(self, a: float, b: float, c: float, t_ns: int) -> None:
        self.x, self.y = a, b


class SilRobot:
    """Plant + evader of ``scenario`` behind DDS topics on domain ``domain`` (see the module doc)."""

    def __init__(self, scenario, domain: int, *, seed: int = 0, target_topic: str = "/target",
                 target_type: str = "point", target_frame: str = "odom", world_frame: str = "odom",
                 base_frame: str = "base_link", odom_topic: str | None = "/odom", cmd_vel_topic: str = "/cmd_vel",
                 cmd_vel_stamped: bool = False, rate_hz: float = 50.0) -> None:
        from ddr_pursuit.bridge.ros2.node import Ros2Node
        from ddr_pursuit.bridge.ros2.target import TARGET_TYPES
        from ddr_pursuit.bridge.ros2.types import Odometry, Twist, TwistStamped
        from ddr_pursuit.runtime.games import games_for

        from .plant import DDRPlant, PlantConfig
        from .plant_transport import SimulatedEvader
        prm = scenario.params
        self.prm, self.dt = prm, 1.0 / rate_hz
        self.node = Ros2Node(domain)
        self.cmd_reader = self.node.reader(cmd_vel_topic, TwistStamped if cmd_vel_stamped else Twist, "default")
        self.cmd_stamped = bool(cmd_vel_stamped)
        self.odom_writer = self.node.writer(odom_topic, Odometry) if odom_topic else None
        self.target_cls = TARGET_TYPES[target_type]
        self.target_writer = self.node.writer(target_topic, self.target_cls)
        self.target_frame, self.world_frame, self.base_frame = target_frame, world_frame, base_frame
        self.plant = DDRPlant(PlantConfig.ideal(prm.vp_max, prm.b, prm.r, seed=seed), scenario.pursuer_pose)
        self.evader = SimulatedEvader(scenario, games_for(scenario), seed)
        self.box = _Box()
        self.cmd = (0.0, 0.0)
        self.cmd_ns: int | None = None
        self.started_ns: int | None = None
        self.twists_in = self.zero_twists_in = 0
        self.min_distance = math.inf

    def poll(self, now_ns: int) -> None:
        """Take the Twists that arrived; the newest counts."""
        for s in self.cmd_reader.take(64):
            if not getattr(s, "sample_info", None) or not s.sample_info.valid_data:
                continue
            self.twists_in += 1
            tw = s.twist if self.cmd_stamped else s
            v, w = tw.linear.x, tw.angular.z
            if v == 0.0 and w == 0.0:
                self.zero_twists_in += 1
            self.cmd, self.cmd_ns = (v, w), now_ns
            if self.started_ns is None:
                self.started_ns = now_ns

    def step(self, now_ns: int) -> None:
        """One period: the plant with the current Twist (zero when too old), the evader's strategy."""
        from ddr_pursuit.controller.wheels import unicycle_to_rims
        prm = self.prm
        if self.started_ns is None:
            return  # the world holds still until the controller is up
        v, w = self.cmd
        if self.cmd_ns is None or now_ns - self.cmd_ns > CMD_VEL_TIMEOUT_S * 1e9:
            v = w = 0.0
        u1, u2 = unicycle_to_rims(v, w, prm.b)
        self.plant.set_wheel_command(u1 / prm.r, u2 / prm.r)
        self.plant.step(self.dt)
        self.evader.publish(self.box, now_ns)
        xp, yp, th = self.plant.pose
        self.evader.decide((now_ns - self.started_ns) * 1e-9, xp, yp, th, v, w)
        xe, ye = self.evader.xy
        self.min_distance = min(self.min_distance, math.hypot(xe - xp, ye - yp))

    def publish(self) -> None:
        """Odometry and the target, stamped with the system clock (ROS time)."""
        from ddr_pursuit.bridge.ros2.types import (
            Header,
            Odometry,
            Point,
            PointStamped,
            Pose,
            PoseStamped,
            Quaternion,
            Time,
        )
        sec, nsec = divmod(time.time_ns(), 1_000_000_000)
        xp, yp, th = self.plant.pose
        xe, ye = self.evader.xy
        stamp = Time(sec, nsec)
        if self.odom_writer is not None:
            odo = Odometry(Header(stamp, self.world_frame), self.base_frame)
            odo.pose.pose = Pose(Point(xp, yp, 0.0), Quaternion(0.0, 0.0, math.sin(th / 2), math.cos(th / 2)))
            odo.twist.twist.linear.x, odo.twist.twist.angular.z = self.cmd
            self.odom_writer.write(odo)
        if self.target_frame == self.base_frame:  # what an on-board tracker sees
            dx, dy, c, s = xe - xp, ye - yp, math.cos(th), math.sin(th)
            xe, ye = c * dx + s * dy, -s * dx + c * dy
        h, p = Header(stamp, self.target_frame), Point(xe, ye, 0.0)
        self.target_writer.write(PointStamped(h, p) if self.target_cls is PointStamped
                                 else PoseStamped(h, Pose(p, Quaternion())))

    def run(self, seconds: float, clock=time.monotonic_ns) -> None:
        """Poll, step and publish every period for ``seconds`` [s] of wall time (absolute deadlines)."""
        period = int(self.dt * 1e9)
        t0 = clock()
        k = 0
        while clock() - t0 < seconds * 1e9:
            now = clock()
            self.poll(now)
            self.step(now)
            self.publish()
            k += 1
            time.sleep(max(0.0, (t0 + k * period - clock()) * 1e-9))

    def summary(self) -> dict:
        """What arrived and where the game ended (one JSON object)."""
        xp, yp, _ = self.plant.pose
        xe, ye = self.evader.xy
        return {"twists_in": self.twists_in, "zero_twists_in": self.zero_twists_in,
                "last_twist": [self.cmd[0], self.cmd[1]], "final_distance": round(math.hypot(xe - xp, ye - yp), 6),
                "min_distance": round(self.min_distance, 6) if math.isfinite(self.min_distance) else None}


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    from . import scenarios
    ap = argparse.ArgumentParser(prog="python -m ddr_pursuit.sim.ros2_robot", description=__doc__.splitlines()[0])
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--scenario", default="capture-default")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rate", type=float, default=50.0)
    ap.add_argument("--evader", default=None)
    ap.add_argument("--target-topic", default="/target")
    ap.add_argument("--target-type", default="point", choices=("point", "pose"))
    ap.add_argument("--target-frame", default="odom")
    ap.add_argument("--world-frame", default="odom")
    ap.add_argument("--base-frame", default="base_link")
    ap.add_argument("--odom-topic", default=None)
    ap.add_argument("--cmd-vel-topic", default="/cmd_vel")
    ap.add_argument("--cmd-vel-stamped", action="store_true", help="take TwistStamped (Jazzy's diff_drive_controller)")
    a = ap.parse_args(argv)
    sc = scenarios.from_arg(a.scenario)
    if a.evader:
        sc = sc.with_(evader=a.evader, evader_options={})
    robot = SilRobot(sc, a.domain, seed=a.seed, target_topic=a.target_topic, target_type=a.target_type,
                     target_frame=a.target_frame, world_frame=a.world_frame, base_frame=a.base_frame,
                     odom_topic=a.odom_topic, cmd_vel_topic=a.cmd_vel_topic, cmd_vel_stamped=a.cmd_vel_stamped,
                     rate_hz=a.rate)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        robot.run(a.seconds)
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        robot.poll(time.monotonic_ns())  # the controller's last (zero) Twist
        sys.stdout.write(json.dumps(robot.summary()) + "\n")
        sys.stdout.flush()
        robot.node.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
