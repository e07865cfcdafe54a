"""Capture under a real robot's imperfections: the robust law against the best tuned pure pursuit.

Usage::

    python -m tools.bench_robust [--quick] [--jobs 2] [--json out.json] [--plot docs/img/robust-capture.png]

For each parameter set (``A``: Vp = 1, Ve = 0.5, b = l = 1; ``B``: b = 0.25, l = 0.5) and each
imperfection row (:data:`ROWS`), every pursuer plays every start of :data:`STARTS` (24
reduced-space starts in units of ``l``: all quadrants, both y half-axes beyond ``y_c``, the x
axis, next to the capture circle, behind the robot, 4-5 l away) in the lockstep SIL runner
(through ``controller.loop``; the whole observation late by the row's delay, the evader's
position noisy, the plant with the row's lag and acceleration bound). Pursuers:

* ``robust``: the default capture law, configured with the row's *known* robot (delay,
  acceleration bound, lag, noise; never the evader's true speed);
* ``exact``: the thesis's bang-bang law (``policy="exact"``, its default options);
* ``pp`` / ``pp-rev``: pure pursuit, forward-only / reversing, heading gain swept over
  :data:`GAINS` per row and evader; the best gain with 100 % capture (lowest mean time) is
  reported ("the best tuned pure pursuit").

Evaders: ``capture-optimal`` and ``best-response`` for the time comparison; the robust law
also plays every other evader of the library (capture rate). The time ratio is the capture
time over the ideal game's value at the start for the evader's *true* speed. Switches per
second count wheel-command reversals (a wheel going from above ``+wmax/2`` to below
``-wmax/2`` or back), both wheels; a plant with acceleration bound ``a`` needs ``2 wmax / a``
[s] per reversal. Work is spread over ``--jobs`` processes (runs are independent and seeded).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from functools import lru_cache

import numpy as np

from ddr_pursuit.runtime.progress import bar

#: reduced-space starts (x, y) in units of l
STARTS = ((1.08, 0.0), (3.0, 0.0), (-2.0, 0.0), (0.0, 3.0), (0.0, -3.0), (0.0, 4.5), (0.0, -4.5), (1.2, 0.5),
          (-0.8, -0.9), (0.3, 1.3), (2.0, 2.0), (-2.0, 2.0), (-2.0, -3.0), (2.0, -2.0), (3.0, 3.0), (-3.5, 1.5),
          (1.0, -4.0), (-4.0, -1.0), (4.0, 1.0), (0.5, 2.5), (-0.5, -2.5), (1.5, -1.0), (-1.5, 0.8), (2.5, -3.5))
#: the issue-21 starts (in units of l): on the x axis just outside the circle, far behind the robot,
#: on the y axis just beyond y_c (2 l at Ve/Vp = 0.5) ahead and behind
NEW_STARTS = ((1.05, 0.0), (-1.05, 0.0), (0.0, -6.0), (0.0, 2.1), (0.0, -2.1))
STARTS = STARTS + NEW_STARTS
QUICK_STARTS = STARTS[:24:4] + NEW_STARTS
#: parameter sets: name -> (vp, ve, b, l)
SETS = {"A": (1.0, 0.5, 1.0, 1.0), "B": (1.0, 0.5, 0.25, 0.5)}


def set_params(name: str) -> tuple:
    """(vp, ve, b, l) of a set name: ``A`` / ``B`` (Ve = 0.5) or with the evader speed appended,
    ``A0.7``, ``B0.9`` (Ve [m/s] = 0.7, 0.9)."""
    vp, ve, b, l = SETS[name[0]]
    return (vp, float(name[1:]) if len(name) > 1 else ve, b, l)
#: imperfection rows: name -> delay [s], noise [m], accel_max [rad/s^2], tau [s], ve factor [-]
ROWS = {
    "ideal": (0.0, 0.0, 0.0, 0.0, 1.0),
    "delay 20 ms": (0.02, 0.0, 0.0, 0.0, 1.0),
    "delay 50 ms": (0.05, 0.0, 0.0, 0.0, 1.0),
    "delay 100 ms": (0.1, 0.0, 0.0, 0.0, 1.0),
    "noise 2 cm": (0.0, 0.02, 0.0, 0.0, 1.0),
    "noise 5 cm": (0.0, 0.05, 0.0, 0.0, 1.0),
    "accel 4 rad/s2": (0.0, 0.0, 4.0, 0.0, 1.0),
    "accel 10 rad/s2": (0.0, 0.0, 10.0, 0.0, 1.0),
    "lag 50 ms": (0.0, 0.0, 0.0, 0.05, 1.0),
    "evader +20 %": (0.0, 0.0, 0.0, 0.0, 1.2),
    "realistic": (0.05, 0.02, 10.0, 0.05, 1.0),
    "delay 30 ms": (0.03, 0.0, 0.0, 0.0, 1.0),
    "delay 80 ms": (0.08, 0.0, 0.0, 0.0, 1.0),
    "all combined": (0.05, 0.05, 4.0, 0.05, 1.2),
    "delay 50 ms + accel 4": (0.05, 0.0, 4.0, 0.0, 1.0),
    "delay 50 ms stamped": (0.05, 0.0, 0.0, 0.0, 1.0),
}
#: rows whose observations carry honest stamps (their capture time): the age is measured from them at
#: connect (:func:`connect_age`) and handed to the law, whatever the robot file declares. The boxes keep
#: the arrival stamps: the law's ``delay`` is the age at arrival, and it predicts the evader over
#: ``delay`` + the stamp's age, so capture stamps as well would count the age twice (measured, set B
#: best-response: 0.943 told on arrival stamps, 0.969 told on capture stamps, 1.147 capture stamps told
#: nothing, 1.078 neither)
STAMPED = frozenset(("delay 50 ms stamped",))
#: what the robust law is told, by pursuer name: the row's values times this factor, every key (a 0 is
#: declared too); 0: nothing declared, the robot file silent (the law's own defaults apply)
DECLARED = {"robust": 1.0, "robust-none": 0.0, "robust-x0.25": 0.25, "robust-x4": 4.0,
            "robust-delay": 1.0, "robust-accel": 1.0}
#: diagnostic pursuers told only some keys (the rest undeclared): which missing knowledge costs
ONLY = {"robust-delay": ("delay",), "robust-accel": ("accel_max",)}
GAINS = (3.0, 5.0, 8.0, 12.0, 20.0, 30.0, 50.0)
TIME_EVADERS = ("capture-optimal", "best-response")
#: the issue-21 evaders (sim.evaders): timed against pure pursuit tuned for each of them too
HARD_EVADERS = ("lookahead", "minimax", "juke", "jitter")
OTHER_EVADERS = ("still", "straight", "sinusoidal", "random", "flee", "greedy", "escape", "deviate")
DT = 0.01
DURATION = 40.0


@lru_cache(maxsize=4096)
def _value(vp, ve, b, l, x, y) -> float:
    """The ideal game's value [s] at the reduced start ``(x, y)`` [m]."""
    return float(_game(vp, ve, b, l).value(x, y))


@lru_cache(maxsize=8)
def _game(vp, ve, b, l):
    from ddr_pursuit.controller.capture import CaptureGame
    from ddr_pursuit.controller.params import CaptureParams
    return CaptureGame(CaptureParams(vp, ve, b, l))


def reversals(wl: np.ndarray, wr: np.ndarray, wmax: float) -> int:
    """Wheel-command reversals [-]: crossings between ``> +wmax/2`` and ``< -wmax/2``, both wheels."""
    n = 0
    for w in (wl, wr):
        s = np.where(w > 0.5 * wmax, 1, np.where(w < -0.5 * wmax, -1, 0))
        s = s[s != 0]
        n += int(np.count_nonzero(s[1:] != s[:-1]))
    return n


def connect_age(delay: float, noise: float, seed: int, seconds: float = 1.0) -> float | None:
    """The observation age [s] a run measures at connect from honest stamps: the row's sensing stamped, its
    ages through the product's estimator for ``seconds`` [s] before the start (the inputs stream while the
    session waits to be ready), the median handed over as ``tell_robot(delay=...)`` would be."""
    from ddr_pursuit.controller.clock_offset import ClockOffset
    from ddr_pursuit.runtime.bringup.ages import delay_to_tell
    from ddr_pursuit.sim.evader import Observation
    from ddr_pursuit.sim.sensing import Sensing
    probe, ages, obs = Sensing(delay, noise, DT, seed=seed, stamped=True), ClockOffset("bench", shared=True), Observation()
    for k in range(int(round(seconds / DT))):
        obs.t = k * DT
        seen = probe.observe(obs)
        ages.observe(int(round(seen.t * 1e9)), int(round(obs.t * 1e9)))
    return delay_to_tell(ages)


def play(params: tuple, start: tuple, imperfection: tuple, pursuer: str = "robust", gain: float = 0.0,
         evader: str = "capture-optimal", seed: int = 0, stamped: bool = False):
    """One lockstep run through the loop: ``params`` = (vp, ve, b, l), ``start`` = reduced (x, y) [m],
    ``imperfection`` = a :data:`ROWS` value (``stamped``: its stamps are honest, and the robust law is told
    the age measured from them at connect, :func:`connect_age`); ``pursuer`` ``robust`` (told the
    robot's delay, noise, acceleration bound and lag), ``exact``, ``pp`` or ``pp-rev`` (heading ``gain`` [1/s]).
    Returns ``(SimResult, time / value)``: the value of the ideal game for the evader's true speed
    (``None`` when not captured)."""
    from ddr_pursuit.sim import runner, scenarios
    from ddr_pursuit.sim.plant import PlantConfig
    from ddr_pursuit.sim.sensing import Sensing
    vp, ve, b, l = params
    delay, noise, accel, tau, vef = imperfection
    x, y = start
    sc = scenarios.custom("capture", vp=vp, ve=ve, b=b, l=l, x=x, y=y, evader=evader, duration=DURATION)
    ve_true = ve * vef
    kw = dict(dt=DT, seed=seed, plant_config=PlantConfig.ideal(vp, b, 1.0, tau=tau, accel_max=accel, seed=seed),
              ve_true=ve_true if vef != 1.0 else None)
    if delay or noise:
        kw["sensing"] = Sensing(delay, noise, DT, seed=1000 + seed)
    if evader == "best-response":
        kw["evader_options"] = {"accel_max": accel, "tau": tau}
    if pursuer in DECLARED:
        f = DECLARED[pursuer]
        told = {k: min(v * f, hi) for k, v, hi in (("delay", delay, 0.5), ("noise", noise, 1.0),
                                                   ("accel_max", accel, math.inf), ("tau", tau, 1.0))
                if f and k in ONLY.get(pursuer, (k,))}
        measured = connect_age(delay, noise, 1000 + seed) if stamped else None
        if measured is not None:  # honest stamps: the measured age replaces whatever was declared
            told["delay"] = measured
        kw["pursuer_options"] = {"capture_options": {"policy": "robust", "period": DT, **told}}
    elif pursuer == "exact":
        kw["pursuer_options"] = {"capture_options": {"policy": "exact"}}
    else:
        kw["pursuer"] = "pure-pursuit"
        kw["pursuer_options"] = {"k_heading": gain, "reverse": pursuer == "pp-rev"}
    r = runner.run(sc, **kw)
    return r, (r.time / _value(vp, ve_true, b, l, x, y) if r.outcome == "captured" else None)


def run_one(task: tuple) -> dict:
    """One run: ``(set, row, pursuer, gain, evader, start index, quick)`` -> outcome, time ratio, reversals/s."""
    sname, row, pursuer, gain, evader, i, quick = task
    vp, ve, b, l = set_params(sname)
    x, y = (QUICK_STARTS if quick else STARTS)[i]
    r, ratio = play((vp, ve, b, l), (x * l, y * l), ROWS[row], pursuer, gain, evader, seed=i, stamped=row in STAMPED)
    return {"set": sname, "row": row, "pursuer": pursuer, "gain": gain, "evader": evader, "start": i,
            "outcome": r.outcome, "time": r.time, "ratio": ratio,
            "rev_per_s": reversals(r.col("wl"), r.col("wr"), vp) / max(r.time, DT)}


def _grid_of(path: str) -> bool | None:
    """The start grid of an earlier ``--json`` [True: --quick, False: full, None: not recorded]."""
    try:
        with open(path) as f:
            q = json.load(f).get("quick")
    except (OSError, ValueError, AttributeError):
        return None
    return q if isinstance(q, bool) else None


def tasks(sets, quick: bool, pursuers=("robust", "exact", "pp", "pp-rev"), gains=GAINS,
          evaders=TIME_EVADERS + HARD_EVADERS + OTHER_EVADERS, rows=tuple(ROWS)) -> list:
    """Every run of the study (or the part named by ``pursuers``, ``gains``, ``evaders``, ``rows``)."""
    n = len(QUICK_STARTS if quick else STARTS)
    out = []
    for s in sets:
        for row in rows:
            for i in range(n):
                for ev in evaders:
                    for rb in DECLARED:
                        if rb in pursuers:
                            out.append((s, row, rb, 0.0, ev, i, quick))
                    if ev not in TIME_EVADERS + HARD_EVADERS:
                        continue
                    if "exact" in pursuers:
                        out.append((s, row, "exact", 0.0, ev, i, quick))
                    for g in gains:
                        for pur in ("pp", "pp-rev"):
                            if pur in pursuers:
                                out.append((s, row, pur, g, ev, i, quick))
    return out


def _stats(runs: list) -> dict:
    n = len(runs)
    cap = [r for r in runs if r["outcome"] == "captured"]
    ratios = [r["ratio"] for r in cap]
    return {"n": n, "captured": len(cap), "mean": float(np.mean(ratios)) if ratios else math.nan,
            "max": float(np.max(ratios)) if ratios else math.nan,
            "rev_per_s": float(np.mean([r["rev_per_s"] for r in runs])) if runs else math.nan}


def summarize(results: list) -> dict:
    """set -> row -> evader -> pursuer -> stats (for pp / pp-rev: the best gain with full capture)."""
    from collections import defaultdict
    groups = defaultdict(list)
    for r in results:
        groups[(r["set"], r["row"], r["evader"], r["pursuer"], r["gain"])].append(r)
    out: dict = {}
    for (s, row, ev, pur, g), runs in groups.items():
        st = _stats(runs)
        st["gain"] = g
        slot = out.setdefault(s, {}).setdefault(row, {}).setdefault(ev, {})
        if pur in ("pp", "pp-rev"):
            best = slot.get(pur)
            key = (st["captured"] < st["n"], st["mean"] if st["captured"] else math.inf)
            if best is None or key < (best["captured"] < best["n"], best["mean"] if best["captured"] else math.inf):
                slot[pur] = st
        else:
            slot[pur] = st
    return out


def _cell(st: dict | None, gain: bool = False) -> str:
    if st is None:
        return "-"
    c = f"{st['captured']}/{st['n']}"
    if not st["captured"]:
        return c
    g = f" k={st['gain']:g}" if gain else ""
    return f"{c}, {st['mean']:.3f} (max {st['max']:.3f}){g}"


def table(summary: dict, s: str, ev: str) -> str:
    """Markdown table for one parameter set and evader: each robust variant that ran (told exactly,
    told nothing, told x0.25 / x4), the exact law, the best tuned pure pursuits, and each robust
    variant's mean over the best pure pursuit's."""
    rows = summary.get(s, {})
    variants = [v for v in DECLARED if any(v in rows.get(r, {}).get(ev, {}) for r in rows)] or ["robust"]
    head = " | ".join(f"{v}: captured, mean (max) time / value, reversals/s" for v in variants)
    lines = [f"| imperfection | {head} | exact bang-bang | best pure pursuit, forward "
             f"| best pure pursuit, reversing | " + " | ".join(f"{v} / best pp" for v in variants) + " |",
             "|---" * (4 + 2 * len(variants)) + "|"]
    for row in ROWS:
        if row not in rows:
            continue
        d = rows[row].get(ev, {})
        pps = [p for p in (d.get("pp"), d.get("pp-rev")) if p and p["captured"] == p["n"]]
        best = min((p["mean"] for p in pps), default=math.nan)
        cells, ratios = [], []
        for v in variants:
            rb = d.get(v)
            cells.append(_cell(rb) + (f", {rb['rev_per_s']:.2f}/s" if rb else ""))
            q = rb["mean"] / best if rb and rb["captured"] == rb["n"] and math.isfinite(best) else math.nan
            ratios.append(f"{q:.3f}")
        lines.append(f"| {row} | " + " | ".join(cells) + f" | {_cell(d.get('exact'))} | {_cell(d.get('pp'), True)} "
                     f"| {_cell(d.get('pp-rev'), True)} | " + " | ".join(ratios) + " |")
    return "\n".join(lines)


def other_table(summary: dict, s: str) -> str:
    """Robust law against the rest of the library: captured per row and evader."""
    lines = ["| imperfection | " + " | ".join(OTHER_EVADERS) + " |", "|---" * (len(OTHER_EVADERS) + 1) + "|"]
    for row in ROWS:
        d = summary.get(s, {}).get(row, {})
        cells = []
        for ev in OTHER_EVADERS:
            st = d.get(ev, {}).get("robust")
            cells.append("-" if st is None else f"{st['captured']}/{st['n']}")
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(summary: dict, path: str) -> None:
    """Heatmap: mean capture-time ratio per imperfection (rows) and pursuer (columns), per set and evader."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    purs = ("robust", "exact", "pp", "pp-rev")
    panels = [(s, ev) for s in summary for ev in TIME_EVADERS]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels) + 1.5, 6.0), squeeze=False,
                             gridspec_kw={"wspace": 0.08})
    for k, (ax, (s, ev)) in enumerate(zip(axes[0], panels)):
        m = np.full((len(ROWS), len(purs)), np.nan)
        for i, row in enumerate(ROWS):
            for j, p in enumerate(purs):
                st = summary[s].get(row, {}).get(ev, {}).get(p)
                if st and st["captured"] == st["n"]:
                    m[i, j] = st["mean"]
        im = ax.imshow(m, cmap="viridis_r", vmin=0.9, vmax=1.6, aspect="auto")
        for i, row in enumerate(ROWS):
            for j, p in enumerate(purs):
                st = summary[s].get(row, {}).get(ev, {}).get(p)
                txt = "-" if st is None else (f"{m[i, j]:.2f}" if np.isfinite(m[i, j]) else f"{st['captured']}/{st['n']}")
                ax.text(j, i, txt, ha="center", va="center", fontsize=7, color="w" if np.isfinite(m[i, j]) and m[i, j] > 1.3 else "k")
        ax.set_xticks(range(len(purs)), ["robust", "exact", "pp fwd\n(best k)", "pp rev\n(best k)"], fontsize=8)
        ax.set_yticks(range(len(ROWS)), list(ROWS) if k == 0 else [""] * len(ROWS), fontsize=8)
        vp, ve, b, l = set_params(s)
        ax.set_title(f"set {s} (b={b:g}, l={l:g}), {ev}", fontsize=9)
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.6, label="mean capture time / game value (blank: not all captured)")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


#: chapter-3 scenarios of the tracking table (both optimal players, the pursuer wins in the ideal model)
#: ``name+random``: that start against fig3.12's random evader (headings held 0.5 s), an evader the
#: configure-time check does not play, to see whether its refusals on wide margins are real
TRACK_SCENARIOS = ("fig3.6", "fig3.7", "fig3.8", "fig3.10", "fig3.12", "fig3.6+random", "fig3.10+random")
#: tracking runs last this long [s] (the issue's target: the whole run within +-TRACK_TOL of L)
TRACK_DURATION = 60.0
TRACK_TOL = 0.1


def track_one(task: tuple) -> dict:
    """``(scenario, row)`` -> the largest ``|d - L| / L`` [-] over the run (the smallest tolerance
    within which the chapter-3 pursuer still tracks) and the final one; the band game's outcome
    (fig4.2) for the same row. The evader-position noise sets the estimator's (Kalata) gains."""
    from ddr_pursuit.controller.capture.robust import kalata_gains
    from ddr_pursuit.sim import runner, scenarios
    from ddr_pursuit.sim.plant import PlantConfig
    from ddr_pursuit.sim.sensing import Sensing
    name, row = task
    delay, noise, accel, tau, vef = ROWS[row]
    base, _, evader = name.partition("+")
    sc = scenarios.get(base)
    if evader:
        sc = sc.with_(evader=evader, evader_options=scenarios.get("fig3.12").evader_options)
    p = sc.params
    kw = dict(dt=DT, plant_config=PlantConfig.ideal(p.vp_max, p.b, p.r, tau=tau, accel_max=accel))
    if delay or noise:
        kw["sensing"] = Sensing(delay, noise, DT, seed=3)
    if vef != 1.0:
        kw["ve_true"] = p.ve_max * vef
    est: dict[str, float] = {}  # the run's estimator gains, if any: the check plays the same
    if noise and sc.game == "track":
        a, b = kalata_gains(noise, DT)
        est = {"estimator_alpha": a, "estimator_beta": b}
        kw["pursuer_options"] = {"estimator": est}
    if sc.game == "track":
        from ddr_pursuit.controller.track import TrackingGame
        from ddr_pursuit.controller.track_check import real_wheel_refusal
        xp, yp, th = sc.pursuer_pose
        phi = math.atan2(yp - sc.evader_xy[1], xp - sc.evader_xy[0])
        t0 = time.perf_counter()
        why = real_wheel_refusal(TrackingGame(p), th, phi, delay=delay, accel_max=accel, tau=tau, noise=noise,
                                 tol=TRACK_TOL, r=p.r, **est)
        check_s = time.perf_counter() - t0
        # played told nothing (what the robot does when its file is silent), for the whole duration
        r = runner.run(sc.with_(track_tol=1e6, duration=TRACK_DURATION), **kw)
        dev = np.abs(r.col("d") - p.L) / p.L
        return {"scenario": name, "row": row, "max_dev": float(dev.max()), "final_dev": float(dev[-1]),
                "max_dev_after_2s": float(dev[int(2.0 / DT):].max()), "refused": why,
                "check_s": check_s}
    r = runner.run(sc, **kw)
    return {"scenario": name, "row": row, "outcome": r.outcome, "final_d": float(r.col("d")[-1])}


def track_table(rows: list) -> str:
    """Markdown: per imperfection, the chapter-3 pursuer's largest distance error over the run (told
    nothing) and whether the configure-time check refuses that robot when it is declared (``refused``)
    or accepts it (``ok`` when the run held +-TRACK_TOL, ``MISS`` when it did not); the band game."""
    by = {(r["scenario"], r["row"]): r for r in rows}
    head = " | ".join(f"{n}: max |d-L|/L, declared" for n in TRACK_SCENARIOS)
    lines = [f"| imperfection | {head} | fig4.2 band game |", "|---" * (len(TRACK_SCENARIOS) + 2) + "|"]
    for row in ROWS:
        if (TRACK_SCENARIOS[0], row) not in by:
            continue
        cells = []
        for n in TRACK_SCENARIOS:
            r = by[(n, row)]
            verdict = "refused" if r.get("refused") else ("ok" if r["max_dev"] <= TRACK_TOL else "MISS")
            cells.append(f"{r['max_dev']:.3f}, {verdict}")
        b = by[("fig4.2", row)]
        lines.append(f"| {row} | " + " | ".join(cells) + f" | {b['outcome']} (d = {b['final_d']:.2f} m) |")
    ch3 = [r for r in rows if "max_dev" in r]
    held = sum(1 for r in ch3 if r["refused"] and r["max_dev"] <= TRACK_TOL)
    missed = sum(1 for r in ch3 if not r["refused"] and r["max_dev"] > TRACK_TOL)
    cost = sorted(r.get("check_s", math.nan) for r in ch3)
    lines.append(f"\n{sum(1 for r in ch3 if r['refused'])} of {len(ch3)} refused, {held} of them held anyway; "
                 f"{missed} accepted and missed. Configure-time check: median {1000 * cost[len(cost) // 2]:.0f} ms, "
                 f"max {1000 * cost[-1]:.0f} ms.")
    return "\n".join(lines)


def scenario_table(gains=(2.0, 3.0, 5.0, 8.0, 12.0, 20.0, 30.0)) -> str:
    """Markdown: capture time [s] at the thesis's starts (ideal plant, through the loop): the robust
    law, the exact law, the game value, pure pursuit at its default gain 2 and at its best gain."""
    from ddr_pursuit.sim import runner, scenarios
    lines = ["| scenario | robust (default) [s] | exact bang-bang [s] | game value [s] | pure pursuit k = 2 [s] "
             "| best pp forward [s] | best pp reversing [s] | robust / best pp |", "|---" * 8 + "|"]
    for name in ("fig6.13", "fig6.15", "fig6.17", "capture-default"):
        sc = scenarios.get(name)
        rob = runner.run(sc)
        ex = runner.run(sc, pursuer_options={"capture_options": {"policy": "exact"}})
        best = {}
        for rev in (False, True):
            for g in gains:
                r = runner.run(sc, pursuer="pure-pursuit", pursuer_options={"k_heading": g, "reverse": rev})
                if r.outcome == "captured" and (rev not in best or r.time < best[rev][1]):
                    best[rev] = (g, r.time)
        k2 = runner.run(sc, pursuer="pure-pursuit").time
        bt = min(v[1] for v in best.values())
        lines.append(f"| {name} | {rob.time:.3f} | {ex.time:.3f} | {rob.predicted_time:.3f} | {k2:.3f} "
                     f"| {best[False][1]:.3f} (k={best[False][0]:g}) | {best[True][1]:.3f} (k={best[True][0]:g}) "
                     f"| {rob.time / bt:.3f} |")
    return "\n".join(lines)


def _opcodes(f, *args) -> int:
    """The bytecodes CPython executes for ``f(*args)`` (and what it calls): the work itself, the same on every
    machine and every run, without the machine's jitter."""
    n = [0]

    def trace(frame, event, arg):
        frame.f_trace_opcodes = True
        if event == "opcode":
            n[0] += 1
        return trace

    sys.settrace(trace)
    try:
        f(*args)
    finally:
        sys.settrace(None)
    return n[0]


def perf(n: int = 20000, ops: bool = False) -> list[dict]:
    """p50 / p99 [ns] of one capture-policy step (CPython, this machine): the exact law, the robust
    law for the ideal robot and for the "realistic" row (50 ms of delay at 100 Hz: a 5-period
    prediction), on a moving evader at 100 Hz time stamps (open loop: the pose ignores the commands),
    then the robust law inside whole closed-loop runs (:func:`_closed_loop_tails`). For the robust law
    ``p50_ns`` / ``p99_ns`` time its command (observation in, command out), ``after_*`` its measurements
    once the command is out (``housekeep``), ``tick_*`` the two together: the whole work of a tick.
    ``ops``: bytecodes (:func:`_opcodes`) instead of nanoseconds, and no fixed-work row."""
    import time as _t

    from ddr_pursuit.controller.capture.robust import build_capture_policy
    from ddr_pursuit.controller.params import CaptureParams
    from ddr_pursuit.runtime.games import capture_table
    out = []
    d, nz, a, tau, _ = ROWS["realistic"]
    real = {"policy": "robust", "delay": d, "noise": nz, "accel_max": a, "tau": tau}
    for name, sname, opts, side in (("exact", "A", {"policy": "exact"}, 1.0),
                                    ("robust (ideal robot)", "A", {"policy": "robust"}, 1.0),
                                    ("robust (realistic robot)", "A", real, 1.0),
                                    ("robust (ideal, exact-law zone, B0.9)", "B0.9", {"policy": "robust"}, 0.02),
                                    ("robust (realistic, axis zone, B0.9)", "B0.9", real, 0.02)):
        prm = CaptureParams(*set_params(sname))
        table = capture_table(prm)
        pol = build_capture_policy(table, prm, table.time_to_capture, opts)
        pol.reset()
        clock = _t.perf_counter_ns
        cmd = getattr(pol, "command", pol.step)
        after = getattr(pol, "housekeep", None)
        samples = [0] * n
        later = [0] * n
        xe, ye = 3.0, 1.0
        for i in range(n + 200):
            t_ns = i * 10_000_000
            xe += 0.004
            ye = side * (1.0 + 0.5 * math.sin(i * 0.01))  # side 0.02: next to the axis (the zone)
            if ops and i >= 200:
                samples[i - 200] = _opcodes(cmd, 0.001 * i, 0.0, 0.0, xe, ye, math.nan, math.nan, t_ns)
                later[i - 200] = _opcodes(after) if after is not None else 0
                continue
            t0 = clock()
            cmd(0.001 * i, 0.0, 0.0, xe, ye, math.nan, math.nan, t_ns)
            t1 = clock()
            if after is not None:
                after()
            t2 = clock()
            if i >= 200:
                samples[i - 200] = t1 - t0
                later[i - 200] = t2 - t1
        out.append(_tails(name, samples, later if after is not None else None))
    out.extend(_closed_loop_tails(ops))
    if not ops:
        out.append(_fixed_work_tail(n))
    return out


def _tails(name: str, command: list, after: list | None) -> dict:
    """p50 / p99 [ns] of the command times, and (``after`` given, tick by tick) of the work after the send and of
    the two together."""
    n = len(command)
    r = {"policy": name, "n": n}

    def put(key: str, v: list) -> None:
        v = sorted(v)
        r[key + "p50_ns"] = v[n // 2] if n else 0
        r[key + "p99_ns"] = v[int(n * 0.99)] if n else 0

    put("", command)
    if after is not None:
        put("after_", after)
        put("tick_", [c + a for c, a in zip(command, after)])
    return r


#: closed-loop timing: (case name, set, imperfection row, starts): the policy steps of whole runs through the
#: plant, the loop and a capture-optimal evader, so the law spends its steps where a real pursuit does
CLOSED_LOOP = (("robust (realistic robot, closed loop, A)", "A", "realistic", STARTS[:12]),
               ("robust (realistic robot, closed loop, B)", "B", "realistic", STARTS[:12]),
               ("robust (ideal robot, closed loop, B)", "B", "ideal", STARTS[:12]))


def _closed_loop_tails(ops: bool = False) -> list[dict]:
    """p50 / p99 [ns] of the robust law inside whole lockstep runs (:func:`play`, told nothing): its ``command``
    (the loop's update) and its ``housekeep`` (after the send) timed by wrappers put on the class for the runs
    and taken off after; a tick's two are paired (``ops``: bytecodes, :func:`_opcodes`)."""
    import time as _t

    from ddr_pursuit.controller.capture.robust import RobustCapturePolicy as C
    clock = _t.perf_counter_ns
    out = []
    for name, sname, row, starts in CLOSED_LOOP:
        command: list[int] = []
        after: list[int] = []
        cmd, hk = C.command, C.housekeep

        def timed_cmd(self, *args, _f=cmd, _s=command, _a=after):
            if ops:
                _s.append(_opcodes(_f, self, *args))
            else:
                t0 = clock()
                _f(self, *args)
                _s.append(clock() - t0)
            _a.append(0)

        def timed_hk(self, _f=hk, _a=after):
            if ops:
                k = _opcodes(_f, self)
            else:
                t0 = clock()
                _f(self)
                k = clock() - t0
            if _a:
                _a[-1] += k

        C.command, C.housekeep = timed_cmd, timed_hk  # type: ignore[method-assign]
        try:
            vp, ve, b, l = set_params(sname)
            for x, y in starts:
                play((vp, ve, b, l), (x * l, y * l), ROWS[row], "robust-none")
        finally:
            C.command, C.housekeep = cmd, hk  # type: ignore[method-assign]
        out.append(_tails(name, command, after))
    return out


def _fixed_work(k: int = 400) -> float:
    """The same few hundred float additions every call: Python work that does not vary."""
    s = 0.0
    for i in range(k):
        s += i * 0.5
    return s


def _fixed_work_tail(n: int) -> dict:
    """p50 / p99 [ns] of :func:`_fixed_work`, timed as a policy step is: the machine's own tail beside the law's (on
    this 2-vCPU VM work that never varies shows p99 of 1.5-2.4 x its p50; the law's work varies 1.1 x)."""
    import time as _t
    clock = _t.perf_counter_ns
    samples = [0] * n
    for i in range(n + 200):
        t0 = clock()
        _fixed_work()
        dt = clock() - t0
        if i >= 200:
            samples[i - 200] = dt
    samples.sort()
    return {"policy": "fixed work (the machine's own tail)", "n": n, "p50_ns": samples[n // 2],
            "p99_ns": samples[int(n * 0.99)]}


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m tools.bench_robust", description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="6 starts instead of 24")
    ap.add_argument("--sets", default="A,B", help="parameter sets (A, B; A0.7, B0.9: with that Ve [m/s])")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--json", help="write every run and the summary here")
    ap.add_argument("--plot", help="write the heatmap PNG here (e.g. docs/img/robust-capture.png)")
    ap.add_argument("--perf", action="store_true", help="only time one policy step (p50 / p99) and exit")
    ap.add_argument("--ops", action="store_true",
                    help="with --perf: bytecodes per tick instead of time (deterministic: the work, not the machine)")
    ap.add_argument("--rounds", type=int, default=1,
                    help="with --perf: this many rounds, each printed, then the median of each figure over them")
    ap.add_argument("--pursuers", default="robust,exact,pp,pp-rev", help="part of the study: pursuers to run")
    ap.add_argument("--gains", help="part of the study: pure-pursuit gains (default: all of GAINS)")
    ap.add_argument("--evaders", help="part of the study: evaders (default: all)")
    ap.add_argument("--from-json", dest="from_json", help="print the tables (and --plot) of an earlier --json, run nothing")
    ap.add_argument("--merge", action="append", default=[],
                    help="add the runs of an earlier --json (runs of the same set, row, pursuer, gain, evader "
                         "and start are replaced by this run's)")
    ap.add_argument("--rows", help="part of the study: imperfection rows, comma-separated (default: all)")
    ap.add_argument("--no-track", dest="no_track", action="store_true", help="skip the tracking-mode table")
    ap.add_argument("--track", action="store_true", help="only the tracking-mode table (chapters 3 and 4)")
    ap.add_argument("--scenarios", action="store_true",
                    help="only the thesis's capture scenarios against pure pursuit at its best gain")
    return ap


def _print_perf(rounds: int, ops: bool = False) -> None:
    """:func:`perf` ``rounds`` times, each round printed with the machine's load, then (more than one round) the
    median p50 and p99 [us] of each policy over the rounds: one round's p99 moves with the machine's jitter."""
    import statistics
    every: dict[str, list[dict]] = {}
    for k in range(rounds):
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
        if rounds > 1:
            print(f"round {k + 1} of {rounds} (load {load:.2f})")
        for r in (perf(2000, ops=True) if ops else perf()):
            every.setdefault(r["policy"], []).append(r)
            print(f"{r['policy']:<42} {_figures(r, ops)}   (n={r['n']})")
    if rounds > 1:
        print(f"median of {rounds} rounds")
        for name, rs in every.items():
            med = {k: statistics.median(r[k] for r in rs) for k in rs[0] if k.endswith("_ns")}
            tick = (f", tick {min(r['tick_p99_ns'] for r in rs) / 1000:.1f}-{max(r['tick_p99_ns'] for r in rs) / 1000:.1f}"
                    if "tick_p99_ns" in med else "")
            print(f"{name:<42} {_figures(med)}   (command p99 of the rounds "
                  f"{min(r['p99_ns'] for r in rs) / 1000:.1f}-{max(r['p99_ns'] for r in rs) / 1000:.1f}{tick} us)")


def _figures(r: dict, ops: bool = False) -> str:
    """``p50 / p99`` [us] of a :func:`perf` row: the command, and where timed the work after the send and the tick
    (``ops``: the row counts bytecodes, printed as they are)."""
    f, u, d = (1, "ops", 0) if ops else (1000, "us", 1)
    s = f"p50 {r['p50_ns'] / f:6.{d}f} {u}   p99 {r['p99_ns'] / f:6.{d}f} {u}"
    if "tick_p99_ns" in r:
        s += (f"   after the send p50 {r['after_p50_ns'] / f:5.{d}f} p99 {r['after_p99_ns'] / f:5.{d}f}"
              f"   tick p50 {r['tick_p50_ns'] / f:5.{d}f} p99 {r['tick_p99_ns'] / f:5.{d}f} {u}")
    return s


def _print_saved(path: str, plot_path: str | None) -> int:
    """The tables (and the heatmap) of an earlier ``--json`` run, running nothing."""
    with open(path) as f:
        saved = json.load(f)
    summary = summarize(saved["runs"])
    for s in sorted(summary):
        for ev in TIME_EVADERS:
            print(f"\n## set {s}; evader {ev}\n")
            print(table(summary, s, ev))
    if plot_path:
        plot(summary, plot_path)
    return 0


def _run_grid(work: list, jobs: int) -> tuple[list, float]:
    """Every run of ``work`` (in ``jobs`` forked workers when > 1) and the wall time [s] it took."""
    t0 = time.perf_counter()
    if jobs > 1:
        import multiprocessing as mp
        with mp.get_context("fork").Pool(jobs) as pool, bar(len(work), "runs") as b:
            results = []
            for r in pool.imap(run_one, work, chunksize=8):  # in order, as pool.map
                results.append(r)
                b.update()
    else:
        with bar(len(work), "runs") as b:
            results = []
            for t in work:
                results.append(run_one(t))
                b.update()
    return results, time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.perf:
        _print_perf(1 if args.ops else max(1, args.rounds), args.ops)
        return 0
    # (no "evader +20 %" row: the chapter-3 optimal evader runs at its game's speed whatever its body can do)
    track_work = [(n, row) for n in TRACK_SCENARIOS + ("fig4.2",) for row in ROWS if row != "evader +20 %"]
    if args.scenarios:
        print(scenario_table())
        return 0
    if args.track:
        print(track_table([track_one(t) for t in track_work]))
        return 0
    sets = [s for s in args.sets.split(",") if s]
    for s in sets:
        if s[:1] not in SETS or (len(s) > 1 and not s[1:].replace(".", "", 1).isdigit()):
            print(f"bench_robust: unknown set {s!r} (one of {', '.join(SETS)})", file=sys.stderr)
            return 2
    if args.from_json:
        return _print_saved(args.from_json, args.plot)
    for path in args.merge:  # a run's start is an index into its grid: only runs of the same grid merge
        grid = _grid_of(path)
        if grid != bool(args.quick):
            have = {None: "an unknown grid (written before the grid was recorded)", True: "the --quick grid",
                    False: "the full grid"}[grid]
            print(f"bench_robust: --merge {path}: its runs are on {have}, this run is on the "
                  f"{'--quick' if args.quick else 'full'} one (the starts are numbered differently)", file=sys.stderr)
            return 2
    gains = tuple(float(g) for g in args.gains.split(",")) if args.gains else GAINS
    evaders = tuple(args.evaders.split(",")) if args.evaders else TIME_EVADERS + HARD_EVADERS + OTHER_EVADERS
    rows = tuple(args.rows.split(",")) if args.rows else tuple(ROWS)
    unknown = [r for r in rows if r not in ROWS]
    if unknown:
        print(f"bench_robust: unknown rows {unknown} (one of {', '.join(ROWS)})", file=sys.stderr)
        return 2
    work = tasks(sets, args.quick, tuple(args.pursuers.split(",")), gains, evaders, rows)
    results, wall = _run_grid(work, args.jobs)
    n_new = len(results)
    for path in args.merge:
        with open(path) as f:
            old = json.load(f)["runs"]
        key = lambda r: (r["set"], r["row"], r["pursuer"], r["gain"], r["evader"], r["start"])  # noqa: E731
        have = {key(r) for r in results}
        results += [r for r in old if key(r) not in have and r["set"] in sets]
    summary = summarize(results)
    print(f"# bench_robust: {n_new} runs in {wall:.0f} s ({len(results) - n_new} merged from {args.merge}) on {platform.node()} ({platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cpus, Python {platform.python_version()}), jobs={args.jobs}, dt={DT} s")
    for s in sets:
        vp, ve, b, l = set_params(s)
        for ev in TIME_EVADERS + HARD_EVADERS:
            if not any(ev in d for d in summary.get(s, {}).values()):
                continue  # not in this part of the study
            print(f"\n## set {s}: Vp={vp:g}, Ve={ve:g}, b={b:g}, l={l:g}; evader {ev}\n")
            print(table(summary, s, ev))
        if any(ev in d for d in summary.get(s, {}).values() for ev in OTHER_EVADERS):
            print(f"\n## set {s}: robust law against the rest of the library (captured)\n")
            print(other_table(summary, s))
    track_rows: list = []
    if not args.no_track and track_work:  # (--no-track: no section, and no table of nothing)
        print("\n## tracking modes: chapter 3 (constant distance, graceful band) and chapter 4 (band game)\n")
        with bar(len(track_work), "tracking runs") as b:
            for t in track_work:
                track_rows.append(track_one(t))
                b.update()
        print(track_table(track_rows))
    if args.plot:
        plot(summary, args.plot)
        print(f"\nplot: {args.plot}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"summary": summary, "runs": results, "track": track_rows, "wall_s": wall,
                       "quick": bool(args.quick)}, f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
