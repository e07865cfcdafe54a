"""One bring-up from a robot file to its table: open the bench, run the sequence, stop on every ending.

SIGTERM and SIGHUP raise :class:`controller.session.Terminated` (SIGINT KeyboardInterrupt)
inside :func:`run_bringup`; whatever ends it -- the last check, a failed check, an
exception, a signal -- the ``finally`` puts zero and disarm on the wire before the bus closes.
"""
from __future__ import annotations

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.session import signals_raise

from .can_rig import CanRig
from .can_steps import Settings, run_can
from .observers import NoObserver, SimObserver
from .step_response import robot_file_lines

__all__ = ["run_bringup", "SUPPORTED_TRANSPORTS"]

#: output.transport values the bring-up has a check list for
SUPPORTED_TRANSPORTS = ("can", "mavlink")
#: the bench's default push (frozen: one instance shared by every call)
_SETTINGS = Settings()


def run_bringup(rf, *, sil: bool, fault: str = "none", settings: Settings = _SETTINGS, observer=None,
                say=lambda text: None, on_tick=None, dt_s: float = 0.01, sim_args=(), arm_s: float | None = None) -> dict:
    """Bring up robot file ``rf``; returns ``{"checks": [...], "bus": ..., "drive": ..., "sil": ..., "fault": ...}``.

    ``sim_args``: extra options of the simulated autopilot (MAVLink tests). ``arm_s`` [s]: MAVLink only, switch
    to GUIDED and arm for at most this long (``--mavlink-arm``).
    ``observer`` defaults to the emulated wheels with ``sil``, else nobody (wheel-side checks SKIP).
    Raises ParameterError for a transport without a check list or a bad bus; Terminated / KeyboardInterrupt
    after the stop is on the wire.
    """
    transport = rf["output.transport"]
    if transport not in SUPPORTED_TRANSPORTS:
        raise ParameterError(f"output.transport = {transport!r}: the bring-up checks CAN drives and MAVLink "
                             "autopilots (a ROS 2 base is brought up with its own controller's tools)")
    if transport == "mavlink":
        return _mavlink(rf, sil, fault, say, sim_args, None if settings.step_response else False, arm_s)
    observer = observer or (SimObserver() if sil else NoObserver())
    with signals_raise():
        rig = CanRig(rf, sil=sil, fault=fault, dt_s=dt_s, on_tick=on_tick)
        try:
            checks = run_can(rig, settings, observer, say)
        finally:
            rig.close()
    est = getattr(rig, "wheel_response", None)
    return {"source": rf.source, "drive": rf["can.drive"], "bus": rig.bus_spec, "sil": sil, "fault": fault,
            "checks": checks, "wheel_response": est, "paste": robot_file_lines(est) if est else None}


def _mavlink(rf, sil: bool, fault: str, say, sim_args, steps, arm_s: float | None = None) -> dict:
    from .mavlink_steps import run_mavlink
    if fault != "none":
        raise ParameterError(f"sil fault={fault!r}: the faults are the CAN drives' (a MAVLink bring-up takes none)")
    extra: dict = {}
    with signals_raise():
        checks = run_mavlink(rf, sil=sil, say=say, sim_args=sim_args, steps=steps, out=extra, arm_s=arm_s)
    url = "udpin:127.0.0.1 (simulated Rover)" if sil else rf["mavlink.url"]
    return {"source": rf.source, "drive": "mavlink", "bus": url, "sil": sil, "fault": fault, "checks": checks,
            "vehicle_response": extra.get("vehicle_response"), "paste": extra.get("paste")}
