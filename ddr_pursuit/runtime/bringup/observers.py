"""Who sees the wheels: a motor-side encoder cannot tell a mirrored motor or a wrong gear ratio.

The drives read their motors, and the bridge maps motor to wheel with the robot
file's own gear ratio and directions, so a wrong ``robot.direction_*`` or
``robot.gear_ratio`` is invisible on the bus: the readback always matches the
command. Only someone looking at the wheel can say which way and how far it turned.
An observer reports that: :class:`SimObserver` reads the emulated wheels (``--sil``),
:class:`OperatorObserver` asks the person at the bench, :class:`NoObserver` (no
terminal, ``--json``) makes those checks SKIP.

Protocol: :meth:`~NoObserver.intro` before arming and :meth:`~NoObserver.report` after
the final stop may block (questions); :meth:`~NoObserver.begin` / :meth:`~NoObserver.end`
around each wheel's spin must not (the drives are armed and must be fed every tick).
"""
from __future__ import annotations

import math
import sys

__all__ = ["SimObserver", "OperatorObserver", "NoObserver", "WHEELS"]

WHEELS = ("left", "right")
TWO_PI = 2.0 * math.pi


class NoObserver:
    """Nobody watches: the wheel-side checks are SKIPped."""

    #: allowed gear error [%] (None: the bring-up's tolerance)
    tolerance_pct: float | None = None
    what = "nobody watched the wheels (no terminal, --json or --no-ask)"

    def intro(self, expected_rad) -> None:
        """Before arming: each wheel will turn about ``expected_rad[i]`` [rad] forward, left then right."""

    def begin(self, rig, i: int) -> None:
        """Wheel ``i`` starts its spin (never blocks)."""

    def end(self, rig, i: int) -> None:
        """Wheel ``i`` ended its spin (never blocks)."""

    def report(self, i: int) -> float | None:
        """After the stop: wheel ``i``'s real turn during its spin [rad], or None (not observed)."""
        return None


class SimObserver(NoObserver):
    """The emulated wheels' true angles (the SIL plays the operator's eyes)."""

    what = "the emulated wheel"

    def __init__(self) -> None:
        self._a0, self._turn = [0.0, 0.0], [None, None]

    def begin(self, rig, i: int) -> None:
        self._a0[i] = rig.true_wheel_angles()[i]

    def end(self, rig, i: int) -> None:
        self._turn[i] = rig.true_wheel_angles()[i] - self._a0[i]

    def report(self, i: int) -> float | None:
        return self._turn[i]


class OperatorObserver(NoObserver):
    """Asks the operator (``ask(prompt) -> str``, default :func:`input`-like with prompts on stderr) which
    way and how many turns each wheel made; counting turns by eye is rough, hence the wider tolerance."""

    tolerance_pct = 25.0
    what = "the operator"

    def __init__(self, ask=None) -> None:
        self.ask = ask or _ask_stderr

    def intro(self, expected_rad) -> None:
        left, right = (e / TWO_PI for e in expected_rad)
        self.ask(f"Wheels in the air? Put a mark on each tyre. The left wheel will turn about {left:.2f} turns, "
                 f"then the right one about {right:.2f}, forward as the robot drives forward; watch them, you "
                 "will be asked afterwards. Enter to start: ")

    def report(self, i: int) -> float | None:
        way = self.ask(f"Which way did the {WHEELS[i]} wheel turn during its spin? [f]orward, [b]ackward, "
                       "[n]ot at all, [s]kip: ").strip().lower()[:1]
        if way == "n":
            return 0.0
        if way not in ("f", "b"):
            return None
        text = self.ask(f"About how many turns did the {WHEELS[i]} wheel make? ").strip()
        try:
            turns = abs(float(text))
        except ValueError:
            return None
        return (turns if way == "f" else -turns) * TWO_PI if math.isfinite(turns) else None


def _ask_stderr(prompt: str) -> str:
    sys.stderr.write(prompt)
    sys.stderr.flush()
    return sys.stdin.readline()
