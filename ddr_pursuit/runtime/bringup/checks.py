"""Bring-up verdicts, the PASS/FAIL table and the step-response arithmetic (pure: no I/O, no clock).

A :class:`Check` is one row: what was checked, what was measured, what was
expected, the verdict (``PASS``, ``FAIL`` or ``SKIP``: could not be measured here)
and, when it did not pass, a hint naming what to change in the robot file. A check that passed may still
carry ``warnings`` (a vehicle limit that costs capture time, with the value to set): the table prints them
under their row whatever the verdict, so a piped or logged bring-up shows them as a terminal does.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

__all__ = ["Check", "PASS", "FAIL", "SKIP", "VERDICTS", "exit_status", "table", "as_json", "ratio_error",
           "settle_latency", "mean"]

PASS, FAIL, SKIP = "PASS", "FAIL", "SKIP"
VERDICTS = (PASS, FAIL, SKIP)


@dataclass
class Check:
    """One row of the bring-up table (``name`` e.g. ``left.direction``; ``hint`` shown unless PASS;
    ``warnings`` one sentence each, always shown)."""

    name: str
    measured: str
    expected: str
    verdict: str
    hint: str = ""
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict={self.verdict!r}: one of {', '.join(VERDICTS)}")


def exit_status(checks) -> int:
    """0 when no check FAILed (SKIPs allowed), else 1."""
    return 1 if any(c.verdict == FAIL for c in checks) else 0


def table(checks) -> str:
    """The checks as an aligned text table (one row each; hints, and every warning, on their own indented line)."""
    head = ("check", "measured", "expected", "verdict")
    rows = [(c.name, c.measured, c.expected, c.verdict) for c in checks]
    w = [max(len(r[i]) for r in rows + [head]) for i in range(4)]
    line = lambda r: "  ".join(f"{r[i]:<{w[i]}}" for i in range(4)).rstrip()  # noqa: E731
    out = [line(head), line(tuple("-" * n for n in w))]
    for c, r in zip(checks, rows):
        out.append(line(r))
        if c.hint and c.verdict != PASS:
            out.append(f"    -> {c.hint}")
        out += [f"    warning: {w}" for w in c.warnings]
    n_fail = sum(c.verdict == FAIL for c in checks)
    n_skip = sum(c.verdict == SKIP for c in checks)
    n_warn = sum(len(c.warnings) for c in checks)
    out.append(f"{len(checks) - n_fail - n_skip} passed, {n_fail} failed, {n_skip} skipped"
               + (f", {n_warn} warning{'s' if n_warn != 1 else ''}" if n_warn else ""))
    return "\n".join(out)


def as_json(checks) -> list[dict]:
    """The checks as plain dicts (``--json``)."""
    return [asdict(c) for c in checks]


def mean(values) -> float:
    """Arithmetic mean; NaN for no values (NaN samples are skipped)."""
    vals = [v for v in values if v == v]
    return sum(vals) / len(vals) if vals else math.nan


def ratio_error(measured: float, commanded: float) -> float:
    """Signed relative error of ``measured`` against ``commanded`` [%]: 0 is exact, -100 standing still,
    -200 the opposite way at the same speed. NaN if either is not finite or ``commanded`` is 0."""
    if not (math.isfinite(measured) and math.isfinite(commanded)) or commanded == 0.0:
        return math.nan
    return 100.0 * (measured / commanded - 1.0)


def settle_latency(samples, t_step: float, before: float, after: float, fraction: float = 0.63) -> float:
    """Time from a command step at ``t_step`` [s] (``before`` -> ``after``, any unit) until the response
    first covers ``fraction`` of it [s]; NaN if it never does. ``samples``: (t [s], value) in time order."""
    if before == after or not 0.0 < fraction <= 1.0:
        return math.nan
    level = before + fraction * (after - before)
    rising = after > before
    for t, v in samples:
        if t < t_step or v != v:
            continue
        if (v >= level) if rising else (v <= level):
            return t - t_step
    return math.nan
