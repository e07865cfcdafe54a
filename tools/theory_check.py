"""Compare the analytic chapter-6 synthesis (``controller.capture``) with the numerical game value.

The numerical side is :mod:`tools.hji` (semi-Lagrangian DP with a refinement
study); the analytic side is imported lazily so that the solver stays
independent of it. Everything is compared on the nodes of the coarsest grid
(which are nodes of every finer grid), region by region.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ddr_pursuit.controller.params import CaptureParams
from ddr_pursuit.controller.wheels import CONTROL_NAMES

from .hji.refine import Refinement, compare_levels


def _save(fig, path: str) -> None:
    """Write ``fig`` as PNG to ``path`` atomically (a full disk leaves no partial file), then close it."""
    from ddr_pursuit.runtime.files import save_png
    save_png(fig, path, dpi=110)

__all__ = ["CaptureComparison", "compare_capture", "numeric_decision", "format_capture_report",
           "plot_capture_difference", "REGIONS"]

REGIONS = ("I", "II", "III", "escape", "other")


def numeric_decision(ref: Refinement, x, y) -> np.ndarray:
    """Per point: ``"capture"``, ``"escape"`` or ``"undecided"`` from the refinement trend.

    A converging first-order scheme roughly halves the change per halving of
    ``h``; where the evader can avoid capture for ever the numerical value
    instead keeps growing by about the same amount per level (the scheme's
    smearing is all that lets the pursuer win). Rule, with ``d1, d2`` the last
    two changes [s]: escape if the finest value is infinite or ``d2 > 0.8 d1``
    and ``d2 > 0.5`` s; capture if ``|d2| < 0.05`` s or (``|d2| < 0.7 |d1|`` and
    ``|d2| < 0.5`` s); undecided otherwise. Needs >= 3 levels (else everything
    finite is ``"capture"``). A heuristic: reliable away from the decision
    threshold (it separates ``ve = 0.5`` from ``0.787`` for ``vp = b = l = 1``);
    close to the threshold the value converges so slowly that "escape" only
    means "not converged at these grids" (docs/theory-check.md, decision).
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    fine = ref.levels[-1].value(x, y)
    out = np.where(np.isfinite(fine), "capture", "escape").astype(object)
    if len(ref.levels) < 3:
        return out
    d1 = compare_levels(ref.levels[-3], ref.levels[-2], x, y)
    d2 = compare_levels(ref.levels[-2], ref.levels[-1], x, y)
    grows = (d2 > 0.8 * np.abs(d1)) & (d2 > 0.5)
    settles = ((np.abs(d2) < 0.7 * np.abs(d1)) & (np.abs(d2) < 0.5)) | (np.abs(d2) < 0.05)
    out[np.isfinite(fine) & ~settles] = "undecided"
    out[np.isfinite(fine) & grows] = "escape"
    return out


@dataclass
class CaptureComparison:
    """Analytic versus numerical capture time on a lattice of points.

    Attributes
    ----------
    params : CaptureParams
    x, y : ndarray
        Lattice points [m] (coarsest grid nodes with ``l + margin <= r <= r_max``).
    v_num, v_ana : ndarray
        Numerical (finest level) and analytic capture times [s] (``inf`` = escape).
    region, surface : ndarray of str
        The analytic classification of each point.
    ctrl_num, ctrl_ana : ndarray of int
        Best bang-bang corner of the numerical value and the analytic control
        (codes of :mod:`controller.wheels`, -1 unknown).
    tie : ndarray of bool
        The numerical corner choice is a near tie (see ``tie_frac``).
    decision_num : ndarray of str
        :func:`numeric_decision` per point.
    error_estimate : float
        Estimated max numerical error [s] of the finest level (from the refinement).
    trend : ndarray
        Change of the numerical value over the last refinement [s] (NaN with one level).
    point_error : ndarray
        Per-point error estimate of the finest level [s]: Richardson on the last
        change with the point's own order from the last three levels (clipped to
        [0.5, 2]), never below the median estimate; ``inf`` where the value is infinite.
    """

    params: CaptureParams
    x: np.ndarray
    y: np.ndarray
    v_num: np.ndarray
    v_ana: np.ndarray
    region: np.ndarray
    surface: np.ndarray
    ctrl_num: np.ndarray
    ctrl_ana: np.ndarray
    tie: np.ndarray
    decision_num: np.ndarray
    error_estimate: float
    error_estimate_median: float
    trend: np.ndarray
    point_error: np.ndarray
    refinement: Refinement = field(repr=False)

    @property
    def diff(self) -> np.ndarray:
        """``v_num - v_ana`` [s] where both are finite, NaN elsewhere."""
        d = self.v_num - self.v_ana
        d[~(np.isfinite(self.v_num) & np.isfinite(self.v_ana))] = np.nan
        return d

    def region_stats(self) -> dict:
        """Per analytic region: count, median/max |diff| [s], median signed diff [s],
        share of points off by more than the error estimate, control agreement."""
        out = {}
        d = self.diff
        for name in sorted(set(self.region.tolist()), key=_region_key):
            m = self.region == name
            out[name] = _stats(d[m], self.ctrl_num[m], self.ctrl_ana[m], self.tie[m], self.point_error[m])
        out["all"] = _stats(d, self.ctrl_num, self.ctrl_ana, self.tie, self.point_error)
        return out

    def surface_stats(self) -> dict:
        """The same statistics for the points the analytic code puts on a named surface."""
        out = {}
        d = self.diff
        for name in sorted(set(self.surface.tolist())):
            if name in ("", "None"):
                continue
            m = self.surface == name
            out[name] = _stats(d[m], self.ctrl_num[m], self.ctrl_ana[m], self.tie[m], self.point_error[m])
        return out

    def decision_agreement(self) -> float:
        """Share of points where the numerical decision equals the analytic one (undecided counts as not) [-]."""
        ana = np.where(np.isfinite(self.v_ana), "capture", "escape")
        return float(np.mean(ana == self.decision_num)) if ana.size else math.nan

    def decision_confusion(self) -> dict:
        """Counts of (analytic capture|escape) x (numerical capture|escape|undecided)."""
        ana = np.where(np.isfinite(self.v_ana), "capture", "escape")
        return {f"{a}->{n}": int(np.sum((ana == a) & (self.decision_num == n)))
                for a in ("capture", "escape") for n in ("capture", "escape", "undecided")}


def _region_key(name: str):
    return (REGIONS.index(name) if name in REGIONS else len(REGIONS), name)


def _stats(d, cn, ca, tie, err) -> dict:
    ok = np.isfinite(d)
    a = np.abs(d[ok])
    known = (cn >= 0) & (ca >= 0) & ~tie
    return {
        "n": int(d.size),
        "n_finite": int(ok.sum()),
        "median_abs": float(np.median(a)) if a.size else math.nan,
        "max_abs": float(np.max(a)) if a.size else math.nan,
        "median_signed": float(np.median(d[ok])) if a.size else math.nan,
        "share_beyond_error": float(np.mean(a > err[ok])) if a.size else math.nan,
        "control_agree": float(np.mean(cn[known] == ca[known])) if known.any() else math.nan,
        "n_control": int(known.sum()),
    }


def _control_code(c) -> int:
    if c is None:
        return -1
    if isinstance(c, str):
        return CONTROL_NAMES.index(c.lower()) if c.lower() in CONTROL_NAMES else -1
    try:
        return int(c)
    except (TypeError, ValueError):
        return -1


def compare_capture(params: CaptureParams, ref: Refinement, margin: float | None = None,
                    game=None, r_max: float | None = None, tie_frac: float = 0.1) -> CaptureComparison:
    """Evaluate the analytic game on the coarsest nodes and compare with the finest numerical level.

    ``game`` defaults to ``controller.capture.CaptureGame(params)`` (imported
    here, never by the solver). ``margin`` [m] trims the target (default 2 h of
    the coarsest grid); ``r_max`` [m] (default ``0.75 R``) leaves out the outflow
    layer, where the evader reaches the outer data while the pursuer turns
    (measured: about ``ve * pi b / (2 vp)`` plus a few cells, docs/theory-check.md).
    A corner choice counts as a tie when the best two corners' one-step values
    differ by less than ``tie_frac * dt`` [s], i.e. their Hamiltonians by less
    than ``tie_frac``.
    """
    if game is None:
        from ddr_pursuit.controller.capture import CaptureGame  # lazy: the solver must not depend on it
        game = CaptureGame(params)
    base, fine = ref.levels[0], ref.levels[-1]
    margin = 2.0 * base.grid.h if margin is None else float(margin)
    X, Y = base.grid.mesh()
    r = np.hypot(X, Y)
    r_max = 0.75 * base.R if r_max is None else float(r_max)
    mask = base.active & (r >= params.l + margin) & (r <= r_max)
    x, y = X[mask], Y[mask]
    v_num = fine.value(x, y)
    n = x.size
    v_ana = np.empty(n)
    region = np.empty(n, dtype=object)
    surface = np.empty(n, dtype=object)
    ctrl_ana = np.empty(n, dtype=np.int64)
    for k in range(n):
        xk, yk = float(x[k]), float(y[k])
        v_ana[k] = float(game.value(xk, yk))
        c = game.classify(xk, yk)
        region[k] = str(getattr(c, "region", "other") or "other")
        surface[k] = str(getattr(c, "surface", "") or "")
        ctrl_ana[k] = _control_code(getattr(c, "control", None))
    # Numerical corner at the same nodes of the finest grid.
    ii = np.round(x / fine.grid.h).astype(int) + fine.grid.n
    jj = np.round(y / fine.grid.h).astype(int) + fine.grid.n
    ctrl_num = fine.corner[jj, ii]
    tie = ~(fine.margin[jj, ii] > tie_frac * fine.dt)
    trend = (compare_levels(ref.levels[-2], fine, x, y) if len(ref.levels) >= 2
             else np.full(n, np.nan))
    # Per-point Richardson with the point's own observed order, clipped to [0.5, 2]
    # (0.5 makes the estimate 2.4 x the last change where the value barely converges).
    order = np.ones(n)
    if len(ref.levels) >= 3:
        d1 = np.abs(compare_levels(ref.levels[-3], ref.levels[-2], x, y))
        with np.errstate(divide="ignore", invalid="ignore"):
            order = np.clip(np.log2(d1 / np.abs(trend)), 0.5, 2.0)
        order[~np.isfinite(order)] = 1.0
    point_error = np.maximum(np.abs(trend) / (2.0 ** order - 1.0), ref.error_estimate_median)
    point_error[~np.isfinite(point_error)] = np.inf
    return CaptureComparison(params, x, y, v_num, v_ana, region.astype(str), surface.astype(str),
                             ctrl_num, ctrl_ana, tie, numeric_decision(ref, x, y),
                             ref.error_estimate, ref.error_estimate_median, trend, point_error, ref)


def format_capture_report(cmp: CaptureComparison) -> str:
    """A plain-text table of the comparison (what ``ddr-pursuit check capture`` prints)."""
    p, ref = cmp.params, cmp.refinement
    lines = [f"capture game vp={p.vp_max:g} ve={p.ve_max:g} b={p.b:g} l={p.l:g}  "
             f"(rho_v={p.rho_v:.4g}, rho_d={p.rho_d:.4g}, y_c={p.y_c:.4g} m)",
             "refinement: h = " + ", ".join(f"{s.grid.h:g}" for s in ref.levels)
             + "  max|dV| = " + ", ".join(f"{d:.4f}" for d in ref.diffs_max)
             + "  median|dV| = " + ", ".join(f"{d:.4f}" for d in ref.diffs_median)
             + f"  order={ref.order:.2f}",
             f"estimated numerical error of the finest level: max {cmp.error_estimate:.4f} s, "
             f"median {cmp.error_estimate_median:.4f} s; '>err' uses the per-point estimate",
             "",
             f"{'region':<16}{'n':>6}{'median|d|':>11}{'max|d|':>9}{'med d':>9}{'>err':>7}{'ctrl ok':>9}"]
    for block in (cmp.region_stats(), cmp.surface_stats()):
        for name, s in block.items():
            lines.append(f"{name:<16}{s['n']:>6}{s['median_abs']:>11.4f}{s['max_abs']:>9.4f}"
                         f"{s['median_signed']:>9.4f}{_pct(s['share_beyond_error'], 6, 0)}"
                         f"{_pct(s['control_agree'], 8, 1)}")
        lines.append("")
    lines.append("'-': no point of that row has a control the numerical solution gives a clear sign to")
    lines.append("decision (analytic->numerical): "
                 + ", ".join(f"{k}={v}" for k, v in cmp.decision_confusion().items()))
    return "\n".join(lines)


def _pct(share: float, width: int, digits: int) -> str:
    """``share`` [-] as a percentage cell of ``width`` characters plus '%'; '-' where it is undefined (NaN)."""
    if share != share:
        return f"{'-':>{width + 1}}"
    return f"{100 * share:>{width}.{digits}f}%"


def plot_capture_difference(cmp: CaptureComparison, path: str) -> None:
    """Save a 3-panel figure: numerical value, difference map, control disagreement [png]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    base = cmp.refinement.levels[0]
    h = base.grid.h
    ax_ = base.grid.axis
    shape = (ax_.size, ax_.size)

    def to_img(vals):
        img = np.full(shape, np.nan)
        ii = np.round(cmp.x / h).astype(int) + base.grid.n
        jj = np.round(cmp.y / h).astype(int) + base.grid.n
        img[jj, ii] = vals
        return img

    ext = (ax_[0] - h / 2, ax_[-1] + h / 2, ax_[0] - h / 2, ax_[-1] + h / 2)
    fig, axs = plt.subplots(1, 3, figsize=(16, 5.2))
    vn = np.where(np.isfinite(cmp.v_num), cmp.v_num, np.nan)
    im = axs[0].imshow(to_img(vn), origin="lower", extent=ext, cmap="viridis")
    axs[0].contour(ax_, ax_, to_img(vn), levels=12, colors="w", linewidths=0.5)
    fig.colorbar(im, ax=axs[0], label="numerical V [s]")
    axs[0].set_title("numerical capture time (finest grid)")
    d = cmp.diff
    if np.isfinite(d).mean() >= 0.1:
        lim = np.nanmax(np.abs(d))
        im = axs[1].imshow(to_img(d), origin="lower", extent=ext, cmap="RdBu_r", vmin=-lim, vmax=lim)
        fig.colorbar(im, ax=axs[1], label="V_num - V_analytic [s]")
        beyond = np.where(np.isfinite(d), (np.abs(d) > cmp.point_error).astype(float), np.nan)
        if np.nanmax(beyond, initial=0.0) > 0:
            axs[1].contour(ax_, ax_, to_img(beyond), levels=[0.5], colors="k", linewidths=0.8)
        axs[1].set_title("difference; black: beyond the numerical error")
    else:  # mostly escape analytically: show how the numerical value moves instead
        im = axs[1].imshow(to_img(cmp.trend), origin="lower", extent=ext, cmap="magma")
        fig.colorbar(im, ax=axs[1], label="V(h/4) - V(h/2) [s]")
        axs[1].set_title("change over the last refinement (analytic: escape)")
    ok = (cmp.ctrl_num >= 0) & (cmp.ctrl_ana >= 0)
    agree = np.where(ok & ~cmp.tie, (cmp.ctrl_num == cmp.ctrl_ana).astype(float), np.nan)
    agree = np.where(ok & cmp.tie, 0.5, agree)
    axs[2].imshow(to_img(agree), origin="lower", extent=ext, cmap="RdYlGn", vmin=0, vmax=1)
    axs[2].set_title("control: green agree, red differ, yellow near tie")
    for a in axs:
        a.add_patch(plt.Circle((0, 0), cmp.params.l, fill=False, color="k", lw=1))
        a.set_xlabel("x [m] (pursuer's right)")
        a.set_ylabel("y [m] (heading)")
        a.set_aspect("equal")
    p = cmp.params
    fig.suptitle(f"chapter 6 check: vp={p.vp_max:g} ve={p.ve_max:g} b={p.b:g} l={p.l:g}")
    fig.tight_layout()
    _save(fig, path)


def plot_capture_profiles(cmp: CaptureComparison, path: str, game=None) -> None:
    """Save the value along the +y axis and the +x axis at every refinement level, with the analytic value [png]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = cmp.params
    if game is None:
        from ddr_pursuit.controller.capture import CaptureGame
        game = CaptureGame(p)
    R = cmp.refinement.levels[0].R
    d = np.linspace(p.l * 1.001, R * 0.95, 200)
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.5))
    for ax, (name, xs, ys) in zip(axs, (("+y axis (ahead)", 0 * d, d), ("+x axis (to the right)", d, 0 * d))):
        for s in cmp.refinement.levels:
            ax.plot(d, s.value(xs, ys), lw=1, label=f"numerical h={s.grid.h:g}")
        ana = np.array([game.value(float(a), float(b)) for a, b in zip(xs, ys)])
        ax.plot(d, np.where(np.isfinite(ana), ana, np.nan), "k--", lw=1.5, label="analytic (controller.capture)")
        ax.plot(d, (d - p.l) / (p.vp_max - p.ve_max), ":", color="gray", label="(d-l)/(Vp-Ve)")
        ax.set_xlabel("distance d [m]")
        ax.set_ylabel("time to capture [s]")
        ax.set_title(name)
        ax.grid(alpha=0.3)
        if name.startswith("+y"):
            ax.axvline(p.y_c, color="r", lw=0.8)
            ax.text(p.y_c, ax.get_ylim()[1] * 0.9, " y_c", color="r")
        ax.legend(fontsize=8)
    fig.suptitle(f"vp={p.vp_max:g} ve={p.ve_max:g} b={p.b:g} l={p.l:g}")
    fig.tight_layout()
    _save(fig, path)


def cross_play(params: CaptureParams, sol, starts, game=None, period: float = 0.02,
               t_max: float = 25.0) -> list[dict]:
    """Capture times [s] of every pairing of analytic (A) and numerical (N) feedback strategies.

    ``sol`` is a :class:`tools.hji.Solution` for ``params``; ``starts`` a list of
    ``(x, y)`` [m]. Keys per start: ``V_ana``, ``V_num`` and ``AvA``, ``AvN``,
    ``NvA``, ``NvN`` (pursuer v evader), and ``A+vA``, ``A+vN`` with the analytic
    pursuer given an alignment band (see below). ``AvN > V_ana`` means the numerical
    evader beats the analytic value against the analytic pursuer; ``AvN`` well
    above ``NvN`` means the analytic pursuer is not optimal there. NaN: the play
    left the numerical domain ``|z| <= sol.R`` (the evader ran away).
    """
    from ddr_pursuit.controller.wheels import BACKWARD, CCW, CONTROL_SIGNS, CW, FORWARD

    from .hji.motions import ddr_motions
    from .hji.play import NumericEvader, NumericPursuer, play

    if game is None:
        from ddr_pursuit.controller.capture import CaptureGame
        game = CaptureGame(params)
    p = params
    table = game.table()
    motions, wheels = ddr_motions(p.vp_max, p.b)

    def a_pursuer(x, y):
        su1, su2 = CONTROL_SIGNS[table.control(x, y)]
        return su1 * p.vp_max, su2 * p.vp_max

    def a_evader(x, y):
        return game.evader_heading(x, y)

    # The table rotates unless the state is *exactly* on an axis; sampled at 1/period it
    # overshoots the axis every step and chatters CW/CCW without advancing. "A+" treats a
    # bearing within one period's rotation of the axis as aligned.
    tol = p.vp_max / p.b * period

    def a_pursuer_band(x, y):
        c = table.control(x, y)
        if c in (CW, CCW):
            bearing = abs(math.atan2(x, y))
            if bearing < tol:
                c = FORWARD
            elif math.pi - bearing < tol:
                c = BACKWARD
        su1, su2 = CONTROL_SIGNS[c]
        return su1 * p.vp_max, su2 * p.vp_max

    n_pursuer = NumericPursuer(sol, motions, wheels, p.ve_max)
    n_evader = NumericEvader(sol, motions, p.ve_max)
    out = []
    for x0, y0 in starts:
        row = {"x": float(x0), "y": float(y0), "V_ana": float(game.value(x0, y0)),
               "V_num": float(sol.value(x0, y0))}
        for name, pu, ev in (("AvA", a_pursuer, a_evader), ("AvN", a_pursuer, n_evader),
                             ("A+vA", a_pursuer_band, a_evader), ("A+vN", a_pursuer_band, n_evader),
                             ("NvA", n_pursuer, a_evader), ("NvN", n_pursuer, n_evader)):
            row[name] = play(pu, ev, x0, y0, vp=p.vp_max, ve=p.ve_max, b=p.b, l=p.l,
                             period=period, t_max=t_max, r_max=sol.R)[0]
        out.append(row)
    return out


def track_confusion(gammas=(0.5, 1.0), deltas_deg=(5, 20, 35, 50, 65, 80, 88),
                    ratio_factors=(0.6, 0.85, 0.97, 1.03, 1.15, 1.4), *, vp: float = 1.0, L: float = 1.0,
                    duration: float = 10.0, dt: float = 0.01, progress=None) -> dict:
    """Chapter 3: predicted winner (Theorem 3.8) versus the SIL simulation of both optimal players.

    For each ``gamma = b/L`` [-], ``delta = theta - phi`` [deg] and evader speed
    ``ve = f * rho_c(delta) * vp`` (``rho_c`` the critical ratio of Remark 3.11,
    ``f`` in ``ratio_factors``, skipped when ``ve >= vp``), run
    ``sim.runner.run`` with the game's pursuer against ``track-optimal``.
    Returns the confusion counts and the list of runs. ``progress(done, total)`` is called after
    each combination (skipped ones included; None: not at all).
    """
    from ddr_pursuit.controller.params import TrackParams
    from ddr_pursuit.controller.track import TrackingGame
    from ddr_pursuit.sim.runner import run
    from ddr_pursuit.sim.scenarios import custom

    runs = []
    total, done = len(gammas) * len(deltas_deg) * len(ratio_factors), 0
    for gamma in gammas:
        b = gamma * L
        for dd in deltas_deg:
            phi = math.pi
            theta = phi + math.radians(dd)
            rc = TrackingGame(TrackParams(vp, 0.5 * vp, b, L)).critical_ratio(theta, phi)
            for f in ratio_factors:
                ve = f * rc * vp
                done += 1
                if progress is not None:
                    progress(done - 1, total)
                if not 0.0 < ve < vp:
                    continue
                game = TrackingGame(TrackParams(vp, ve, b, L))
                predicted = "pursuer" if game.pursuer_wins(theta, phi) else "evader"
                sc = custom("track", vp=vp, ve=ve, b=b, L=L, theta=theta, phi=phi,
                            evader="track-optimal", duration=duration)
                res = run(sc, dt=dt)
                simulated = "pursuer" if res.outcome == "tracked" else "evader"
                runs.append({"gamma": gamma, "delta_deg": dd, "rho": ve / vp, "rho_c": rc, "factor": f,
                             "predicted": predicted, "simulated": simulated, "time": res.time})
    if progress is not None:
        progress(total, total)
    conf = {f"{p}->{s}": sum(1 for r in runs if r["predicted"] == p and r["simulated"] == s)
            for p in ("pursuer", "evader") for s in ("pursuer", "evader")}
    return {"confusion": conf, "runs": runs}


def plot_decision_trend(rows: dict, hs, path: str, point=(0.0, 2.0), thesis=None) -> None:
    """Numerical value at ``point`` [m] against the grid spacing, one line per evader speed [png].

    ``rows`` maps ``ve`` [m/s] to the values [s] at the spacings ``hs`` [m]
    (from :func:`tools.hji.refine.solve_capture`); ``thesis`` maps ``ve`` to the
    analytic value [s]. A converging line bends flat as ``h -> 0``; a line that
    keeps rising by the same step per halving is the numerical signature of escape.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for ve, vals in rows.items():
        line, = ax.plot(hs, vals, "o-", label=f"ve={ve:g}")
        if thesis and ve in thesis:
            ax.axhline(thesis[ve], color=line.get_color(), ls=":", lw=1)
    ax.set_xscale("log", base=2)
    ax.invert_xaxis()
    ax.set_xlabel("grid spacing h [m] (finer to the right)")
    ax.set_ylabel(f"numerical V{point} [s]")
    ax.set_title("value under refinement (dotted: analytic value)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)


def us_value_conjecture(params: CaptureParams, d: float) -> float:
    """Conjectured game value [s] on the +y axis at distance ``d`` [m] (docs/theory-check.md, section 3).

    Up to ``y_c`` the thesis's straight chase ``(d - l)/(Vp - Ve)``; beyond it the
    evader leaves the axis at ``atan(b/r)`` and the pursuer holds the bearing with
    a singular control, closing at ``Vp - Ve sqrt(1 + b^2/r^2)`` [m/s]. ``inf`` if
    that rate is <= 0 somewhere on ``[y_c, d]``. Not proven: it matches the
    numerical value at ``Vp = b = l = 1, Ve = 0.5`` to 0.01 s.
    """
    p = params
    if not d > p.l:
        return 0.0
    if d <= p.y_c:
        return (d - p.l) / (p.vp_max - p.ve_max)
    r = np.linspace(p.y_c, d, 4001)
    rate = p.vp_max - p.ve_max * np.sqrt(1.0 + (p.b / r) ** 2)
    if np.min(rate) <= 0.0:
        return math.inf
    f = 1.0 / rate
    return (p.y_c - p.l) / (p.vp_max - p.ve_max) + float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(r)))
