"""Configure-time work of :class:`controller.loop.PursuitController`: validation and policy building.

Nothing here runs on the hot path; everything may allocate and be slow (a
capture table build takes seconds).
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Protocol

from .errors import ParameterError, TableMismatchError
from .policies import BandPolicy, TrackPolicy
from .status import MODE_BAND, MODE_CAPTURE, MODE_NAMES, MODE_TRACK

if TYPE_CHECKING:
    from .policies import _Policy

__all__ = ["validate", "build_policies", "mode_index"]

class DriveParams(Protocol):
    """What the parameters of every mode share: the one robot they all drive."""

    @property
    def vp_max(self) -> float:
        """Top forward speed [m/s]."""
        ...

    @property
    def b(self) -> float:
        """Half the wheel track [m]."""
        ...

    @property
    def r(self) -> float:
        """Wheel radius [m]."""
        ...


def validate(c: dict) -> tuple[int, float, DriveParams]:
    """Check the controller's settings ``c``; returns (mode index, input timeout [s], first given params).

    Raises ParameterError naming the field, the value and the rule.
    """
    mode = mode_index(c["mode"])
    try:
        timeout = float(c["input_timeout_s"])
    except (TypeError, ValueError):
        timeout = math.nan  # refused just below, with the field and the value
    if not (math.isfinite(timeout) and timeout >= 0.0):
        raise ParameterError(f"input_timeout_s={c['input_timeout_s']!r}: must be finite and >= 0 (0 disables)")
    if c["source"] not in ("global", "relative"):
        raise ParameterError(f"source={c['source']!r}: must be 'global' or 'relative'")
    given = [(n, p) for n, p in (("track", c["track"]), ("band", c["band"]), ("capture", c["capture"])) if p is not None]
    if not given:
        raise ParameterError("configure: no mode parameters given (capture=, track= or band=)")
    n0, p0 = given[0]
    for n, p in given[1:]:
        for k in ("vp_max", "b", "r"):
            if getattr(p, k) != getattr(p0, k):
                raise ParameterError(f"{n}.{k}={getattr(p, k)!r} != {n0}.{k}={getattr(p0, k)!r}: all modes drive one robot")
    return mode, timeout, p0


def build_policies(c: dict) -> list:
    """One policy per configured mode (None where no parameters were given), indexed by ``MODE_*``."""
    policies: list[_Policy | None] = [None, None, None]
    if c["track"] is not None:
        game = c["track_game"]
        if game is None:
            from .track import TrackingGame
            game = TrackingGame(c["track"])
        policies[MODE_TRACK] = TrackPolicy(game, c["track"])
    if c["band"] is not None:
        strat = c["band_strategy"]
        if strat is None:
            from .band import BandStrategy
            strat = BandStrategy(c["band"], **c["band_kwargs"])
        policies[MODE_BAND] = BandPolicy(strat, c["band"], _band_phases(strat))
    if c["capture"] is not None:
        table = c["capture_table"]
        if table is None:
            from .capture import CaptureGame, CapturePolicyTable
            table = CapturePolicyTable.build(CaptureGame(c["capture"]), **c["table_kwargs"])
        else:
            built = getattr(getattr(table, "params", None), "key", None)
            if built is not None and built() != c["capture"].key():
                # another partition (and capture circle) than the one the policy assumes
                raise TableMismatchError(f"capture_table: built for {built()}, not for capture={c['capture'].key()}")
            if c["table_kwargs"] and hasattr(table, "check_options"):
                table.check_options(**c["table_kwargs"])  # e.g. the us_band this loop rate needs
        from .capture.robust import build_capture_policy  # the registry of capture laws
        # ttc [s] from the table's value grid when it has one (NaN otherwise)
        policies[MODE_CAPTURE] = build_capture_policy(table, c["capture"], getattr(table, "time_to_capture", None),
                                                      c["capture_options"])
    return policies


def _band_phases(strategy) -> tuple:
    phases = getattr(strategy, "PHASES", None)
    if phases is None:
        from .band import PHASES
        return tuple(PHASES)
    return tuple(phases)


def mode_index(mode) -> int:
    """``"track"``/``"band"``/``"capture"`` or a ``MODE_*`` int -> the ``MODE_*`` int."""
    if isinstance(mode, str):
        if mode in MODE_NAMES:
            return MODE_NAMES.index(mode)
    elif isinstance(mode, int) and not isinstance(mode, bool) and 0 <= mode < len(MODE_NAMES):
        return mode
    raise ParameterError(f"mode={mode!r}: must be one of {MODE_NAMES}")
