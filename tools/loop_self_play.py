"""Closed-loop self-play through the loop: the real controller against the library's optimal evader.

The value ``V`` is only useful to a robot if its controller, sampled at the loop's period,
achieves it. This sweep plays the game as ``ddr-pursuit run --sil`` does: the pursuer is
``controller.loop.PursuitController`` (the partition table, the evader-velocity estimator,
the capture law the default picks for the speed ratio, configured with the runtime's
options for the loop rate, ``ddr_pursuit.runtime.session_run``), stepped in lockstep with the
ideal plant (``sim.runner.run``, ``sil=True``); the evader is ``capture-optimal``
(``CaptureGame.evader_heading``, deciding every period). One row per parameter set, start
and rate: ``V`` [s], the capture time [s] and ``T / V - 1`` [-].

Starts (:func:`sweep_starts`): the best-response study's five (the US beyond ``y_c``,
region III next to it, 45 deg, behind, beside; :func:`tools.best_response.study_starts`)
and a region-II start next to the transition surface, ``(0.3 l, 0.8 y_c)`` (the
``(0.3, 1.15)`` of (1, 0.7, 1, 1)), where the optimal path runs along region I's boundary.
"""
from __future__ import annotations

import math

from ddr_pursuit.controller.params import CaptureParams

__all__ = ["SWEEP_SETS", "RATES", "POLICIES", "sweep_starts", "play", "sweep", "worst_per_set", "format_worst",
           "format_row"]

#: (Vp, Ve, b, l): the best-response study's sets (Ve/Vp 0.5-0.95, b/l 0.25-1) and Ve/Vp = 0.45
SWEEP_SETS = ((1.0, 0.45, 1.0, 1.0),) + tuple((1.0, ve, b, 1.0) for ve in (0.5, 0.7, 0.9, 0.95)
                                              for b in (0.25, 0.5, 1.0))
#: loop rates [Hz]
RATES = (50.0, 100.0, 500.0)


def sweep_starts(p: CaptureParams, v_max: float = 60.0) -> list[tuple[float, float, str]]:
    """Starts ``(x [m], y [m], label)``: the study's (capture states with ``V <= v_max`` [s]) and
    the region-II start next to the transition surface when it is one too."""
    from ddr_pursuit.controller.capture import CaptureGame
    from tools.best_response import study_starts

    out = study_starts(p, v_max)
    x, y = 0.3 * p.l, 0.8 * p.y_c
    g = CaptureGame(p)
    v = g.value(x, y)
    if x * x + y * y > p.l * p.l and math.isfinite(v) and 0.0 < v <= v_max:
        out.append((x, y, "II by the TS"))
    return out


#: capture laws the sweep can play: the runtime's default for the speed ratio, or one named
POLICIES = ("default", "exact", "robust")


def play(p: CaptureParams, x: float, y: float, rate_hz: float, *, policy: str = "default",
         options: dict | None = None) -> dict:
    """One game through the loop from the reduced state ``(x, y)`` [m] at ``rate_hz`` [Hz].

    ``policy``: one of :data:`POLICIES` (``"default"``: the law the runtime picks,
    :func:`controller.capture.robust.default_capture_policy`); ``options``: pursuer options
    that replace the runtime's for this rate and policy. Returns ``V`` [s], ``T`` [s] (``inf`` if
    not captured within ``3 V + 5`` s), ``excess = T / V - 1`` [-] and the pursuer's mode switches."""
    from ddr_pursuit.controller.capture import CaptureGame
    from ddr_pursuit.runtime.session_run import _at_rate  # the runtime's own options for a rate: one source
    from ddr_pursuit.sim.runner import run
    from ddr_pursuit.sim.scenarios import custom

    v = CaptureGame(p).value(x, y)
    sc = custom("capture", vp=p.vp_max, ve=p.ve_max, b=p.b, l=p.l, x=x, y=y, evader="capture-optimal",
                duration=3.0 * v + 5.0)
    if policy not in POLICIES:
        raise ValueError(f"policy={policy!r}: one of {POLICIES}")
    if policy != "default":
        sc = sc.with_(pursuer_options={"capture_options": {"policy": policy}})
    popts = _at_rate(sc, rate_hz) if options is None else options
    res = run(sc, dt=1.0 / rate_hz, sil=True, pursuer_options=popts)
    t = res.capture_time if res.capture_time is not None else math.inf
    return {"V": v, "T": t, "excess": t / v - 1.0, "switches": res.switches}


def sweep(sets=SWEEP_SETS, rates=RATES, *, policy: str = "default", v_max: float = 60.0, starts=None,
          progress=None) -> list[dict]:
    """:func:`play` for every set, start (default :func:`sweep_starts`) and rate; one dict a run
    (``vp, ve, b, l, x, y, label, rate, policy`` and the fields of :func:`play`)."""
    rows = []
    for vp, ve, b, l in sets:
        p = CaptureParams(vp, ve, b, l)
        for x, y, lab in (sweep_starts(p, v_max) if starts is None else starts):
            for hz in rates:
                row = {"vp": vp, "ve": ve, "b": b, "l": l, "x": x, "y": y, "label": lab, "rate": hz,
                       "policy": policy, **play(p, x, y, hz, policy=policy)}
                rows.append(row)
                if progress is not None:
                    progress(row)
    return rows


def format_row(r: dict) -> str:
    """One line of a sweep run: set, start, rate, V and T [s], excess [%]."""
    return (f"Ve={r['ve']:g} b={r['b']:g} {r['label']} ({r['x']:.3g}, {r['y']:.3g}) {r['rate']:g} Hz: "
            f"V={r['V']:.3f} s T={r['T']:.3f} s {100 * r['excess']:+.2f} %")


def worst_per_set(rows: list[dict]) -> list[dict]:
    """Per parameter set and rate: the number of starts, the V range [s] and the largest ``|excess|``
    [-] (signed) with its start."""
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["vp"], r["ve"], r["b"], r["l"]), []).append(r)
    out = []
    for key, rs in groups.items():
        item = {"vp": key[0], "ve": key[1], "b": key[2], "l": key[3], "states": len({(r["x"], r["y"]) for r in rs}),
                "V_min": min(r["V"] for r in rs), "V_max": max(r["V"] for r in rs)}
        for hz in sorted({r["rate"] for r in rs}):
            w = max((r for r in rs if r["rate"] == hz), key=lambda r: abs(r["excess"]))
            item[hz] = (w["excess"], w["label"])
        out.append(item)
    return out


def format_worst(worst: list[dict]) -> str:
    """Markdown table of :func:`worst_per_set` (excess in %)."""
    rates = sorted({k for w in worst for k in w if isinstance(k, float)})
    head = ("| Ve/Vp | b/l | states | V range [s] | " + " | ".join(f"{hz:g} Hz: worst (start)" for hz in rates) + " |\n"
            "|---|---|---|---|" + "---|" * len(rates))
    lines = [head]
    for w in worst:
        cells = " | ".join(f"{100 * w[hz][0]:+.2f} % ({w[hz][1]})" for hz in rates)
        lines.append(f"| {w['ve'] / w['vp']:g} | {w['b'] / w['l']:g} | {w['states']} | {w['V_min']:.2f}-{w['V_max']:.2f} "
                     f"| {cells} |")
    return "\n".join(lines)
