"""The controller's names (modes, lifecycle states, reasons) and its public, read-only status.

Code outside :mod:`controller` reads what the controller did through
:class:`ControllerStatus` (``PursuitController.status``), never through the
controller's private fields: the recorder, the MAVLink telemetry and the run
summaries all use it.
"""
from __future__ import annotations

import math

from .policies import CODE_CAPTURED, code_name

__all__ = [
    "MODE_TRACK", "MODE_BAND", "MODE_CAPTURE", "MODE_NAMES",
    "UNCONFIGURED", "INACTIVE", "ACTIVE", "STATE_NAMES",
    "REASON_OK", "REASON_NO_INPUT", "REASON_STALE", "REASON_ESTIMATING", "REASON_MODE_CHANGE",
    "REASON_EXCEPTION", "REASON_BAD_OUTPUT", "REASON_CLOCK", "REASON_INACTIVE", "REASON_NAMES",
    "COUNTER_NAMES", "ControllerStatus",
]

MODE_TRACK, MODE_BAND, MODE_CAPTURE = 0, 1, 2
MODE_NAMES = ("track", "band", "capture")

UNCONFIGURED, INACTIVE, ACTIVE = 0, 1, 2
STATE_NAMES = ("unconfigured", "inactive", "active")

#: Why the last command is what it is (``PursuitController.reason``).
REASON_OK = 0            # policy output
REASON_NO_INPUT = 1      # a needed input never arrived (or was reset)
REASON_STALE = 2         # a needed input is older than the timeout
REASON_ESTIMATING = 3    # evader velocity not estimated yet (track, band)
REASON_MODE_CHANGE = 4   # the stop-on-edge cycle of a mode change
REASON_EXCEPTION = 5     # the policy raised; see ``fault_type``
REASON_BAD_OUTPUT = 6    # the policy returned a non-finite command
REASON_CLOCK = 7         # now_ns went backwards
REASON_INACTIVE = 8      # not active (after deactivate)
REASON_NAMES = ("ok", "no_input", "stale", "estimating", "mode_change", "exception",
                "bad_output", "clock", "inactive")

#: the controller's event counters [-], in report order
COUNTER_NAMES = ("ticks", "faults", "nan_inputs", "stale_ticks", "busy_reads", "bad_outputs",
                 "saturations", "clock_faults", "mode_changes")


class ControllerStatus:
    """Read-only view of one :class:`controller.loop.PursuitController` (one per controller).

    Every attribute is computed from the controller on access; nothing here
    changes it. Reading allocates (tuples, strings): for recorders, telemetry
    and reports, not for the controller's own hot path.
    """

    __slots__ = ("_c",)

    def __init__(self, controller) -> None:
        self._c = controller

    @property
    def state(self) -> str:
        """Lifecycle state name: ``unconfigured``, ``inactive`` or ``active``."""
        return STATE_NAMES[self._c.state]

    @property
    def mode(self) -> str:
        """Current mode name (``track``, ``band``, ``capture``; ``none`` before configure)."""
        m = self._c.mode
        return MODE_NAMES[m] if m >= 0 else "none"

    @property
    def mode_index(self) -> int:
        """Current mode as its ``MODE_*`` index (-1 before configure)."""
        return self._c.mode

    @property
    def reason(self) -> str:
        """Why the last command is what it is (one of :data:`REASON_NAMES`)."""
        return REASON_NAMES[self._c.reason]

    @property
    def code(self) -> int:
        """The policy's code of the last tick (control / phase index; ``CODE_NONE`` when none)."""
        return self._c.code

    @property
    def region(self) -> str:
        """Readable name of :attr:`code` in the current mode (e.g. ``CW``, ``approach``, ``captured``)."""
        c = self._c
        return code_name(self.mode, c.code) if c.mode >= 0 else "none"

    @property
    def captured(self) -> bool:
        """True when the last tick found the evader inside the capture circle."""
        return self._c.code == CODE_CAPTURED

    @property
    def time_to_capture(self) -> float:
        """The policy's time to capture [s] (NaN when unknown)."""
        return self._c.ttc

    @property
    def command(self) -> tuple[float, float]:
        """Last wheel command (left, right) [rad/s]."""
        w = self._c.wheel_cmd
        return w[0], w[1]

    @property
    def pursuer(self) -> tuple[float, float, float]:
        """Latest valid pursuer pose (x [m], y [m], theta [rad]); NaN before the first."""
        c = self._c
        return c.xp, c.yp, c.th

    @property
    def evader(self) -> tuple[float, float]:
        """Evader position in the world frame (x [m], y [m]) as the last computing tick saw it; NaN before."""
        c = self._c
        return c.xe, c.ye

    @property
    def has_inputs(self) -> bool:
        """True once every input the current mode needs has arrived (fresh or not)."""
        c = self._c
        return c.have_ev and (c.have_pose or (c.relative and c.mode == MODE_CAPTURE))

    @property
    def fault_type(self) -> str:
        """Type name of the last exception the policy raised ("" if none)."""
        return self._c.fault_type

    @property
    def counters(self) -> dict:
        """Event counters (:data:`COUNTER_NAMES`) as a new dict [-]."""
        c = self._c
        return {k: getattr(c, k) for k in COUNTER_NAMES}

    def distance(self) -> float:
        """Pursuer-evader distance [m] from :attr:`pursuer` and :attr:`evader` (NaN when unknown)."""
        c = self._c
        return math.hypot(c.xe - c.xp, c.ye - c.yp)
