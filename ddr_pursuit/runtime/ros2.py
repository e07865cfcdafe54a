"""ROS 2 transport: the target source ``ros2`` in, the output ``ros2-cmd-vel`` and the status out, over DDS.

Per tick: :meth:`Ros2Transport.receive` takes the odometry and target samples
that arrived (:class:`bridge.ros2.target.TargetSource`: frames, stamps on the
loop clock, the jump gate) into the controller's boxes; :meth:`send` writes the
wheel command as ``geometry_msgs/Twist`` (:class:`bridge.ros2.cmd_vel.CmdVelOutput`)
-- a zero Twist while the target or pose is older than ``timeout_s`` -- and,
about once a second, the DiagnosticArray status. The session waits
(``connect_timeout_s``) until a fresh target and pose are in, sending zero
Twists meanwhile. :meth:`stop` writes a zero Twist (and waits for reliable
readers to acknowledge it) on every way the session ends, SIGTERM included.

With ``sil`` the robot and the evader are simulated in a child process
(``python -m ddr_pursuit.sim.ros2_robot``) that takes ``cmd_vel`` and publishes
odometry and the target over DDS like a ROS 2 robot would. ROS 2 runs on the
wall clock only (a ROS graph does not wait for us).
"""
from __future__ import annotations

import os
import subprocess
import sys
import time

from ddr_pursuit import package_root
from ddr_pursuit.bridge.ros2 import require
from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.session import Transport
from ddr_pursuit.controller.wheels import unicycle_to_rims

from .mavlink import _remove  # the SIL children's one scenario hand-off clean-up
from .options import Ros2Options

__all__ = ["Ros2Transport", "SilChild"]


class Ros2Transport(Transport):
    """The controller's DDS endpoints for ``scenario``'s robot (``r``, ``b``, ``vp_max``, ``ve_max``).

    Raises :class:`bridge.ros2.Ros2Unavailable` without cyclonedds and
    ParameterError for a bad option (everything opened so far is closed again).
    """

    def __init__(self, opts: Ros2Options, scenario, *, sil: bool, lockstep: bool, seconds: float, seed: int = 0,
                 evader: str | None = None, rate_hz: float = 50.0) -> None:
        require()
        from ddr_pursuit.bridge.ros2.cmd_vel import CmdVelOutput
        from ddr_pursuit.bridge.ros2.gate import JumpGate
        from ddr_pursuit.bridge.ros2.node import Ros2Node
        from ddr_pursuit.bridge.ros2.stamp import StampClock
        from ddr_pursuit.bridge.ros2.target import TargetSource
        from ddr_pursuit.runtime.games import spec

        if lockstep:
            raise ParameterError("the ros2 transport runs on the wall clock: no --sim-time")
        if opts.odom_topic is None and spec(scenario.game).name != "capture":
            raise ParameterError(f"scenario {scenario.name!r} plays {scenario.game}: without odometry (robot-frame "
                                 f"targets only) only the capture game can be played; give an odometry topic")
        self.opts, self.scenario, self.sil, self.seconds, self.seed, self.evader_name = (
            opts, scenario, sil, seconds, seed, evader)
        self.rate_hz = float(rate_hz)
        prm = scenario.params
        self.r, self.b = prm.r, prm.b
        self.child = None
        self.sil_summary: dict | None = None
        self.status_pub = None
        self._stopped = self._closed = False
        self.stale_ticks = 0
        self._sent = (0.0, 0.0)
        self.node = Ros2Node(opts.domain_id)
        try:
            self.clock = StampClock(use_header=opts.use_header_stamp)
            m = opts.gate_margin
            gate = JumpGate(m * prm.ve_max, robot_speed=m * prm.vp_max, spin=m * prm.vp_max / prm.b,
                            slack=opts.gate_slack_m, reset_s=opts.timeout_s)
            self.source = TargetSource(self.node, target_topic=opts.target_topic, target_type=opts.target_type,
                                       odom_topic=opts.odom_topic, base_frame=opts.base_frame,
                                       world_frame=opts.world_frame, target_qos=opts.target_qos, gate=gate,
                                       clock=self.clock, timeout_s=opts.timeout_s)
            self.cmd = CmdVelOutput(self.node, opts.cmd_vel_topic, r=prm.r, b=prm.b, vp_max=prm.vp_max,
                                    qos=opts.cmd_vel_qos, stamped=opts.cmd_vel_stamped, frame=opts.base_frame,
                                    clock=self.clock)
        except BaseException:
            self.node.close()
            raise

    # -- Transport ------------------------------------------------------------------------
    def open(self, controller) -> None:
        """Bind the boxes, create the status publisher, start the SIL child if asked."""
        from ddr_pursuit.bridge.ros2.status import StatusPublisher
        super().open(controller)
        self.source.bind(controller)
        self.status_pub = StatusPublisher(self.node, controller.status, self.clock, topic=self.opts.status_topic,
                                          period_s=self.opts.status_period_s, extra=self._status_extra)
        if self.sil:
            self.child = self._start_sil()

    def _status_extra(self) -> dict:
        from ddr_pursuit.bridge.target.reasons import words
        c = self.source.counters()
        return {"target_jumps": c["target_jumps"], "wrong_frame": c["wrong_frame"], "stale_ticks": self.stale_ticks,
                "target_refused": words(c["rejected"]) or "none", "odometry_refused": words(c["odometry_rejected"]) or "none"}

    def ready(self, now_ns: int) -> bool:
        return self.source.fresh(now_ns)

    def receive(self, now_ns: int) -> None:
        self.source.poll(now_ns)

    def send(self, now_ns: int, left: float, right: float) -> None:
        if not self.source.fresh(now_ns):
            if self.source.target_ns is not None:
                self.stale_ticks += 1  # stale input stops the robot, whatever the controller computed
            left = right = 0.0
        v, w = self.cmd.send(left, right, now_ns)
        if v == 0.0 and w == 0.0:
            self._sent = (0.0, 0.0)
        else:  # what went out (clipped), back in wheel rates [rad/s] for the record
            u1, u2 = unicycle_to_rims(v, w, self.b)
            self._sent = (u1 / self.r, u2 / self.r)
        sp = self.status_pub
        if sp is not None and sp.due(now_ns):
            sp.publish(now_ns)

    def sent(self) -> tuple[float, float]:
        return self._sent

    def fault(self, now_ns: int) -> str | None:
        return self.child.exited() if self.child is not None else None

    def stop(self, now_ns: int) -> None:
        """A zero Twist (acknowledged by reliable readers, 0.5 s at most) and a last status, both stamped with the
        clock's now rather than ``now_ns`` (the last tick's). Once; never raises."""
        if self._stopped:
            return
        self._stopped = True
        now = time.monotonic_ns()  # stamped now: a stop stamped with the last tick could be dropped as too old
        try:
            self.cmd.stop(now)
        except Exception:  # the base's own cmd_vel timeout stops it then
            pass
        self._sent = (0.0, 0.0)
        if self.status_pub is not None:
            self.status_pub.publish(now, ending="stop")

    def close(self) -> None:
        """Reap the SIL child and delete the participant. Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            if self.child is not None:
                self.sil_summary = self.child.stop()
        finally:
            _remove(getattr(self, "_scenario_file", None))
            self.node.close()

    def report(self, run_s: float = 0.0) -> dict:
        o = self.opts
        out = {
            "transport": "ros2",
            "domain_id": o.domain_id,
            "target": f"{o.target_topic} ({o.target_type}, {o.target_qos})",
            "odometry": o.odom_topic,
            "cmd_vel": f"{o.cmd_vel_topic} ({'TwistStamped' if o.cmd_vel_stamped else 'Twist'})",
            "status_topic": o.status_topic,
            "inputs": self.source.counters(),
            "outputs": dict(self.cmd.counters(), stale_ticks=self.stale_ticks,
                            statuses_out=self.status_pub.published if self.status_pub is not None else 0),
        }
        if self.sil_summary is not None:
            out["sil"] = self.sil_summary
        return out

    # -- the SIL child --------------------------------------------------------------------
    def _start_sil(self) -> "SilChild":
        o = self.opts
        from .scenario import handoff
        scenario_arg, self._scenario_file = handoff(self.scenario)
        args = ["--domain", str(o.domain_id), "--scenario", scenario_arg, "--seconds", repr(self.seconds + 30.0),
                "--seed", str(self.seed), "--rate", repr(self.rate_hz), "--target-topic", o.target_topic,
                "--target-type", o.target_type, "--target-frame", o.world_frame if o.odom_topic else o.base_frame,
                "--world-frame", o.world_frame, "--base-frame", o.base_frame, "--cmd-vel-topic", o.cmd_vel_topic]
        if o.cmd_vel_stamped:
            args += ["--cmd-vel-stamped"]
        if o.odom_topic:
            args += ["--odom-topic", o.odom_topic]
        if self.evader_name:
            args += ["--evader", self.evader_name]
        return SilChild(args)


class SilChild:
    """The parent's handle of ``python -m ddr_pursuit.sim.ros2_robot ARGS`` (run from the repository root)."""

    def __init__(self, args: list[str]) -> None:
        root = package_root()
        self.proc = subprocess.Popen([sys.executable, "-m", "ddr_pursuit.sim.ros2_robot", *args], cwd=root,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def exited(self) -> str | None:
        """Why the child is gone, or None while it runs."""
        rc = self.proc.poll()
        return None if rc is None else f"the simulated ROS 2 robot exited with status {rc}"

    def stop(self) -> dict | None:
        """Terminate and reap it; its JSON summary (or what went wrong). Idempotent."""
        from .mavlink import _stop_child  # the one "terminate, reap, read its last JSON line" helper
        proc, self.proc = self.proc, None
        return _stop_child(proc)


# -- the composition hooks (ddr_pursuit.runtime.TRANSPORTS) ---------------------------------------
def make(opts, scenario, games, seconds: float, rate_hz: float) -> Ros2Transport:
    """The ROS 2 transport of run options ``opts`` (:class:`ddr_pursuit.runtime.options.RunOptions`)."""
    return Ros2Transport(opts.ros2, scenario, sil=opts.sil, lockstep=opts.lockstep, seconds=seconds, seed=opts.seed,
                         evader=opts.evader, rate_hz=rate_hz)



def default_rate(opts) -> float:
    """50 Hz: what ``diff_drive_controller`` bases are usually driven at (its update rate is often 50-100 Hz)."""
    return 50.0


def ready_seconds(opts) -> float:
    """The first fresh target and pose must arrive within ``connect_timeout_s`` [s]."""
    return opts.ros2.connect_timeout_s
