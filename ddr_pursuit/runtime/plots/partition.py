"""The chapter-6 partition of the reduced space on a grid, and its surfaces, drawn on matplotlib axes.

One drawing for both pictures that show it: the partition plot
(``ddr_pursuit.runtime.plots.partition_capture``, Fig. 6.5/6.7) and the reduced-space panel of the run/sim
plot (``ddr_pursuit.runtime.plots.result``). Colours come from :mod:`ddr_pursuit.runtime.plots.palette`. Coordinates are the reduced
space [m]: ``x`` to the robot's right, ``y`` along its heading.
"""
from __future__ import annotations

import math

import numpy as np

from .palette import REGION_CODE, SURFACES, region_cmap

__all__ = ["region_grid", "draw_regions", "draw_surfaces"]


def region_grid(game, xlim: tuple[float, float], ylim: tuple[float, float], n: int, progress=None):
    """Regions and values of ``game`` (a :class:`controller.capture.CaptureGame`) on a grid.

    ``xlim``, ``ylim`` [m] bound the grid, ``n`` points per side. The game is even in ``x`` and
    ``y``: each state is classified at ``(|x|, |y|)``. Returns ``(xs, ys, codes, values)``:
    axes [m], region codes ``[j, i]`` (:data:`ddr_pursuit.runtime.plots.palette.REGION_CODE`, row = y) and the time to
    capture [s] (NaN where there is none). ``progress(rows_done, n)`` after each row.
    """
    p = game.params
    xs, ys = np.linspace(*xlim, n), np.linspace(*ylim, n)
    codes = np.full((n, n), REGION_CODE["captured"], dtype=int)
    values = np.full((n, n), np.nan)
    seen: dict = {}
    for j, y in enumerate(ys):
        for i, x in enumerate(xs):
            ax_, ay = round(abs(float(x)), 12), round(abs(float(y)), 12)
            if ax_ * ax_ + ay * ay <= p.l * p.l:
                continue
            key = (ax_, ay)
            if key not in seen:  # a symmetric grid solves each state once
                d = game.classify(ax_, ay if ay > 0 else 1e-9)  # the DS row: either branch, same value
                seen[key] = (REGION_CODE[d.region], math.nan if d.time_to_capture is None else d.time_to_capture)
            codes[j, i], values[j, i] = seen[key]
        if progress is not None:
            progress(j + 1, n)
    return xs, ys, codes, values


def draw_regions(ax, xs, ys, codes) -> None:
    """Fill the regions of a :func:`region_grid` (palette colours, under everything else)."""
    cmap, lo, hi = region_cmap()
    ax.pcolormesh(xs, ys, codes, cmap=cmap, vmin=lo, vmax=hi, shading="nearest", zorder=0, rasterized=True)


def _mirror4(ax, xs, ys, label=None, **kw) -> None:
    xs, ys = np.asarray(xs), np.asarray(ys)
    for sx, sy in ((1, 1), (-1, 1), (1, -1), (-1, -1)):
        ax.plot(sx * xs, sy * ys, label=label, **kw)
        label = None


def _style(name: str) -> dict:
    color, lw, ls = SURFACES[name]
    return {"color": color, "lw": lw, "ls": ls}


def draw_surfaces(ax, game, E: float, usable: bool = False) -> None:
    """The capture circle and the surfaces of ``game`` out to ``E`` [m], labelled once for a legend:
    BS (barrier), and where the barrier does not split the space TS, US (beyond ``y_c``) and the
    II/III boundary; DS on the x-axis. ``usable``: also the usable part of the circle (Lemma 6.1)."""
    from ddr_pursuit.controller.capture.arcs import tributary_point
    from ddr_pursuit.controller.capture.primary import primary_point, switch_time, ts_point

    p = game.params
    th = np.linspace(0, 2 * math.pi, 361)
    ax.plot(p.l * np.sin(th), p.l * np.cos(th), label="capture circle", **_style("circle"))
    if usable:
        for lo, hi in ((-p.S, p.S), (math.pi - p.S, math.pi + p.S)):
            s = np.linspace(lo, hi, 60)
            ax.plot(p.l * np.sin(s), p.l * np.cos(s), "k-", lw=3.5, label="usable part" if lo < 0 else None)
    tb = min(switch_time(p, p.S), p.l / p.ve_max)
    bs = np.array([primary_point(p, p.S, tb * k / 50) for k in range(51)])
    _mirror4(ax, bs[:, 0], bs[:, 1], label="BS (barrier)", **_style("BS"))
    if not game.barrier_splits_space:
        ts = np.array([ts_point(p, p.s_c + (p.S - p.s_c) * k / 100) for k in range(101)])
        _mirror4(ax, ts[:, 0], ts[:, 1], label="TS (transition)", **_style("TS"))
        if E > p.y_c:
            ax.plot([0, 0], [p.y_c, E], label="US (universal)", **_style("US"))
            ax.plot([0, 0], [-p.y_c, -E], **_style("US"))
        sig = np.linspace(0, 2 * math.pi * p.b / p.vp_max, 400)
        tr = np.array([tributary_point(p, p.y_c, s) for s in sig])
        keep = (tr[:, 1] >= 0) & (tr[:, 0] >= 0)
        tr = tr[: np.argmin(keep) if not keep.all() else len(tr)]
        _mirror4(ax, tr[:, 0], tr[:, 1], label="II/III boundary", **_style("II/III"))
    if E > p.l:
        ax.plot([p.l, E], [0, 0], label="DS (dispersal)", **_style("DS"))
        ax.plot([-E, -p.l], [0, 0], **_style("DS"))
