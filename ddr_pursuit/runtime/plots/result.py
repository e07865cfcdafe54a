"""Figures of a run (``ddr-pursuit sim --plot``, ``ddr-pursuit run``), in the style of the thesis's simulation figures.

Top left: realistic space (both paths, heading / velocity arrows, capture circle or rod,
baseline pursuers dashed). Top right: the game's own space -- capture: the reduced space
(evader in the pursuer frame) over the chapter-6 partition, drawn as the partition plot draws
it (:mod:`ddr_pursuit.runtime.plots.partition`, colours from :mod:`ddr_pursuit.runtime.plots.palette`); track: ``theta - phi`` and the
distance against time (Figs. 3.8-3.13); band: the ``(L, delta)`` plane with ``M = 0``
(Figs. 4.2, 4.4). Bottom: the wheel speeds [rad/s] and the distance [m] over time, on a strip
coloured by the region the state is in (capture). Every legend has a strip of its own below
or beside its axes: none covers data or the caption.
"""
from __future__ import annotations

import math

import numpy as np

from ddr_pursuit.controller.frames import to_reduced
from ddr_pursuit.runtime.files import save_png
from ddr_pursuit.runtime.games import spec

from .palette import (
    BASELINES,
    EVADER,
    LEFT_WHEEL,
    PURSUER,
    REGION_CODE,
    REGION_COLORS,
    REGION_LABELS,
    REGIONS,
    RIGHT_WHEEL,
    TRAJECTORY,
)

__all__ = ["plot_result", "result_figure", "reduced_panel", "track_panel", "band_panel", "time_panel"]

_P, _E = PURSUER, EVADER


def _arrows(ax, x, y, th, color, n=12, scale=1.0):
    idx = np.linspace(0, len(x) - 1, min(n, len(x))).astype(int)
    ax.quiver(x[idx], y[idx], np.cos(th[idx]), np.sin(th[idx]), color=color, angles="xy",
              scale_units="xy", scale=1.0 / scale, width=0.004, zorder=4)


def _realistic(ax, res, baselines):
    d = res.data
    xp, yp, thp, xe, ye = d[:, 1], d[:, 2], d[:, 3], d[:, 4], d[:, 5]
    span = max(np.ptp(np.r_[xp, xe]), np.ptp(np.r_[yp, ye]), 1.0)
    ax.plot(xp, yp, "-", color=_P, lw=1.6, label=f"pursuer ({res.pursuer})")
    ax.plot(xe, ye, "-", color=_E, lw=1.6, label=f"evader ({res.evader})")
    _arrows(ax, xp, yp, thp, _P, scale=0.08 * span)
    if len(xe) > 1:
        ve = np.arctan2(np.gradient(ye), np.gradient(xe))
        _arrows(ax, xe, ye, ve, _E, n=10, scale=0.06 * span)
    ax.plot(xp[0], yp[0], "s", color=_P, ms=7)
    ax.plot(xe[0], ye[0], "o", color=_E, ms=7)
    ax.annotate("P$_I$", (xp[0], yp[0]), textcoords="offset points", xytext=(5, -12), color=_P)
    ax.annotate("E$_I$", (xe[0], ye[0]), textcoords="offset points", xytext=(5, 5), color=_E)
    ax.plot(xp[-1], yp[-1], "s", mfc="none", color=_P, ms=7)
    ax.plot(xe[-1], ye[-1], "o", mfc="none", color=_E, ms=7)
    sc = res.scenario
    spec(sc.game).plot_overlay(ax, sc, xp, yp, xe, ye, lambda c, r, color, **kw: _circle(c, r, color or _P, **kw))
    for name, b in (baselines or {}).items():
        bd = b.data
        ax.plot(bd[:, 1], bd[:, 2], "--", color=BASELINES.get(name, "grey"), lw=1.1,
                label=f"{name}: {b.outcome}" + (f" {b.capture_time:.2f} s" if b.capture_time is not None else ""))
        ax.plot(bd[:, 4], bd[:, 5], ":", color=BASELINES.get(name, "grey"), lw=0.9)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("realistic space (squares: pursuer, circles: evader; filled: start)")
    ax.grid(alpha=0.3)


def _circle(c, r, color, ls="-", fill=False, alpha=1.0):
    from matplotlib.patches import Circle
    return Circle(c, r, ec=color, fc=color if fill else "none", ls=ls, lw=1.2, alpha=alpha, zorder=2)


def _capture_game(res, games):
    game = (games or {}).get("capture")
    if game is None:
        from ddr_pursuit.controller.capture import CaptureGame
        game = CaptureGame(res.scenario.params)
    return game


def _reduced_path(res) -> tuple[np.ndarray, np.ndarray]:
    d = res.data
    xs, ys = np.empty(len(d)), np.empty(len(d))
    for i, row in enumerate(d):
        xs[i], ys[i] = to_reduced(row[1], row[2], row[3], row[4], row[5])
    return xs, ys


def reduced_panel(ax, res, games, n: int = 45):
    """The reduced space over the partition (``n`` grid points per half side), the system trajectory
    and the pursuer's control switches (x)."""
    from .partition import draw_regions, draw_surfaces, region_grid
    p = res.scenario.params
    game = _capture_game(res, games)
    xs, ys = _reduced_path(res)
    lim = float(np.nanmax(np.r_[np.abs(xs), np.abs(ys), 2.0 * p.l])) * 1.15  # NaN rows: no target yet (udp)
    gx, gy, codes, _ = region_grid(game, (-lim, lim), (-lim, lim), 2 * n - 1)
    draw_regions(ax, gx, gy, codes)
    draw_surfaces(ax, game, lim, usable=True)
    ax.plot(xs, ys, "-", color=TRAJECTORY, lw=1.8, label="system trajectory", zorder=6)
    ax.plot(xs[0], ys[0], "o", color=TRAJECTORY, zorder=6)
    sw = [min(int(round(t / res.dt)), len(xs) - 1) for t, who, _ in res.events if who == "pursuer" and t > 0]
    if sw:
        ax.plot(xs[sw], ys[sw], "x", color="k", ms=5, zorder=7, label="control switch")
    for r in REGIONS:  # empty proxies: a legend entry for each region drawn, nothing on the axes
        if (codes == REGION_CODE[r]).any():
            ax.fill([], [], facecolor=REGION_COLORS[r], edgecolor="0.5", label=REGION_LABELS[r])
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (pursuer's right)")
    ax.set_ylabel("y [m] (pursuer's heading)")
    ax.set_title("reduced space over the partition")
    ax.grid(alpha=0.3)


def track_panel(ax, res):
    d = res.data
    phi = np.arctan2(d[:, 2] - d[:, 5], d[:, 1] - d[:, 4])
    delta = np.degrees(np.unwrap(d[:, 3] - phi))
    ax.plot(d[:, 0], delta, color=_P, label="theta - phi [deg]")
    for v in (-270, -180, -90, 0, 90, 180, 270):
        if delta.min() - 30 < v < delta.max() + 30:
            ax.axhline(v, color="grey", lw=0.6, ls=":" if v % 180 else "-")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("theta - phi [deg]")
    ax2 = ax.twinx()
    ax2.plot(d[:, 0], d[:, 8], color=_E, lw=1.0, label="distance [m]")
    sc = res.scenario
    L, tol = sc.params.L, sc.track_tol
    for k, v in enumerate((L * (1 - tol), L * (1 + tol))):
        ax2.axhline(v, color=_E, lw=0.6, ls="--", label="lost band" if k == 0 else None)
    ax2.set_ylim(min(d[:, 8].min(), L * (1 - 1.5 * tol)), max(d[:, 8].max(), L * (1 + 1.5 * tol)))
    ax2.ticklabel_format(useOffset=False)
    ax2.set_ylabel("distance [m] (dashed: lost band)", color=_E)
    ax.set_title("rod vs wheels (parallel: 0 / 180 deg, lost near 90 deg)")
    ax.grid(alpha=0.3)


def band_panel(ax, res):
    d = res.data
    p = res.scenario.params
    phi = np.arctan2(d[:, 2] - d[:, 5], d[:, 1] - d[:, 4])
    delta = np.degrees(np.abs(np.remainder(d[:, 3] - phi + np.pi, 2 * np.pi) - np.pi))
    delta = np.minimum(delta, 180.0 - delta)  # fold onto [0, 90] deg, thesis Fig. B.1
    try:
        from ddr_pursuit.controller.band import BandGame
        g = BandGame(p)
        Ls = np.linspace(max(p.b, g.L_o_star()) * 1.0001, max(d[:, 8].max(), p.L_max) * 1.1, 200)
        ax.plot(Ls, [math.degrees(g.delta_star(L)) for L in Ls], "r-", lw=2, label="M(L, delta) = 0")
    except ValueError:  # no delta* curve for these parameters: the panel without it
        pass
    sc = res.scenario
    if math.isfinite(sc.goal_L):
        ax.axvspan(sc.goal_L - sc.eps, sc.goal_L + sc.eps, color="green", alpha=0.12, label="L_G +- eps")
    ax.plot(d[:, 8], delta, "-", color=_P, label="system")
    ax.plot(d[0, 8], delta[0], "o", color=_P)
    ax.set_xlabel("L [m]")
    ax.set_ylabel("delta [deg] (folded onto [0, 90])")
    ax.set_ylim(-2, 92)
    ax.set_title("(L, delta) space: M > 0 above the red curve")
    ax.grid(alpha=0.3)


def _region_spans(ax, res, games, samples: int = 400) -> None:
    """Shade ``ax`` behind the data by the region of the reduced state over time (palette colours)."""
    game = _capture_game(res, games)
    d = res.data
    idx = np.unique(np.linspace(0, len(d) - 1, min(samples, len(d))).astype(int))
    t = d[idx, 0]
    codes = []
    for i in idx:
        x, y = to_reduced(*d[i, 1:6])
        try:
            codes.append(REGION_CODE[game.classify(x, y).region])
        except (ValueError, KeyError):  # inside the circle (captured) or no characteristic: unshaded
            codes.append(-1)
    edges = np.r_[t[0], 0.5 * (t[1:] + t[:-1]), t[-1]]
    k = 0
    while k < len(codes):
        j = k
        while j + 1 < len(codes) and codes[j + 1] == codes[k]:
            j += 1
        if codes[k] in range(len(REGIONS)):
            ax.axvspan(edges[k], edges[j + 1], color=REGION_COLORS[REGIONS[codes[k]]], lw=0, zorder=0)
        k = j + 1


def time_panel(ax, res, games) -> None:
    """Wheel speeds [rad/s] (left axis; dashed: the limit) and the distance [m] (right axis) against
    time; for capture the background shows the region the state is in."""
    d = res.data
    t = d[:, 0]
    sc = res.scenario
    if sc.game == "capture" and len(d) > 1:
        _region_spans(ax, res, games)
    ax.plot(t, d[:, 6], color=LEFT_WHEEL, lw=1.2, label="left wheel [rad/s]", zorder=3)
    ax.plot(t, d[:, 7], color=RIGHT_WHEEL, lw=1.2, label="right wheel [rad/s]", zorder=3)
    wmax = sc.params.vp_max / sc.params.r
    for k, v in enumerate((wmax, -wmax)):
        ax.axhline(v, color="0.4", lw=0.7, ls="--", label="wheel limit Vp/r" if k == 0 else None)
    lo, hi = min(d[:, 6].min(), d[:, 7].min(), -wmax), max(d[:, 6].max(), d[:, 7].max(), wmax)
    ax.set_ylim(lo - 0.08 * (hi - lo), hi + 0.08 * (hi - lo))
    ax.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("wheel speed [rad/s]")
    ax2 = ax.twinx()
    ax2.plot(t, d[:, 8], color="0.15", lw=1.0, ls="-.", label="distance [m]", zorder=3)
    ax2.set_ylabel("distance [m]")
    title = "wheel speeds and distance over time"
    ax.set_title(title + (" (background: region of the state)" if sc.game == "capture" else ""))
    ax.grid(alpha=0.3)


def _legend_in(slot, ax, ncol: int, extra=()) -> None:
    """The handles of ``ax`` and its twins (plus ``extra``) as a legend filling the strip axes ``slot``."""
    handles, seen = list(extra), set()
    for a in ax.get_shared_x_axes().get_siblings(ax) + [ax]:
        for h, lab in zip(*a.get_legend_handles_labels()):
            if lab not in seen:
                seen.add(lab)
                handles.append(h)
    slot.axis("off")
    if handles:
        slot.legend(handles=handles, loc="upper center", ncol=ncol, fontsize=8, frameon=False, borderaxespad=0.0)


def result_figure(result, baselines: dict | None = None, games: dict | None = None):
    """The figure of ``result`` (not saved): two panels, a legend strip under each, the time panel."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    fig = plt.figure(figsize=(14, 11), layout=ConstrainedLayoutEngine(h_pad=0.06))
    gs = fig.add_gridspec(4, 2, height_ratios=[6.0, 0.9, 2.6, 0.35])
    a, b = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1])
    la, lb = fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[1, 1])
    tp, lt = fig.add_subplot(gs[2, :]), fig.add_subplot(gs[3, :])
    _realistic(a, result, baselines)
    _PANELS[result.scenario.game](b, result, games)
    time_panel(tp, result, games)
    _legend_in(la, a, 2)
    _legend_in(lb, b, 3)
    _legend_in(lt, tp, 4)
    sc = result.scenario
    t = f"{sc.name} ({sc.ref}) — {result.outcome}"
    if result.capture_time is not None:
        t += f" at {result.capture_time:.2f} s"
    if result.predicted_time is not None:
        t += f", game value {result.predicted_time:.2f} s"
    fig.suptitle(t + f", pursuer mode switches: {result.switches}\n" + sc.title, fontsize=10)
    return fig


def plot_result(result, path: str, baselines: dict | None = None, games: dict | None = None) -> str:
    """Write the figure of ``result`` (:func:`result_figure`) to ``path`` (PNG, atomically) and return the path.

    The directory must exist (none is created); an OSError (full disk, no permission)
    leaves no partial file behind.
    """
    fig = result_figure(result, baselines, games)
    save_png(fig, path, dpi=100)
    return path


#: the game-space panel of each game (the figure's right half)
_PANELS = {"capture": reduced_panel, "track": lambda ax, result, games: track_panel(ax, result),
           "band": lambda ax, result, games: band_panel(ax, result)}
