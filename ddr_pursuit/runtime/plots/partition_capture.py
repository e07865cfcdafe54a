"""Fig. 6.5/6.7-like picture of the chapter-6 partition of the reduced space.

Regions coloured (I, II, III, escape; :mod:`ddr_pursuit.runtime.plots.palette`), surfaces drawn in all four
quadrants (BS barrier, TS transition, US universal on the y-axis beyond ``y_c``, DS dispersal
on the x-axis, the corrected II/III boundary), the value (time to capture [s]) as labelled
contours, the capture circle. The legend sits in its own strip beside the axes, never over
them. Where the barrier splits the space (a fast evader, e.g. Ve = 0.787) the capture region
is a thin lens at the circle: a second panel zooms on it so that its regions and value read.
"""
from __future__ import annotations

import numpy as np

from ddr_pursuit.runtime.files import save_png
from ddr_pursuit.runtime.plots.palette import REGION_COLORS, REGION_LABELS, REGIONS, VALUE_LINES
from ddr_pursuit.runtime.plots.partition import draw_regions, draw_surfaces, region_grid

__all__ = ["plot_capture_partition", "partition_figure", "lens_box"]


def lens_box(game) -> tuple[tuple[float, float], tuple[float, float]]:
    """``(xlim, ylim)`` [m] around the upper capture lens (circle to barrier tip), with a margin."""
    from ddr_pursuit.controller.capture.primary import primary_point, switch_time
    p = game.params
    tb = min(switch_time(p, p.S), p.l / p.ve_max)
    bs = np.array([primary_point(p, p.S, tb * k / 50) for k in range(51)])
    w = max(float(np.abs(bs[:, 0]).max()), 0.2 * p.l)
    lo, hi = min(float(bs[:, 1].min()), p.l), float(bs[:, 1].max())
    m = 0.15 * max(hi - lo, 0.2 * w)
    return (-1.15 * w, 1.15 * w), (lo - m, hi + m)


def _levels(values: np.ndarray, n: int) -> np.ndarray | None:
    """About ``n`` round contour levels [s] across the finite values (None: nothing finite to draw)."""
    from matplotlib.ticker import MaxNLocator
    v = values[np.isfinite(values)]
    if v.size < 4 or not v.max() > v.min():
        return None
    lv = MaxNLocator(nbins=n, steps=[1, 2, 2.5, 5, 10]).tick_values(float(v.min()), float(v.max()))
    return lv[(lv > v.min()) & (lv < v.max())]


def _value_contours(ax, xs, ys, values, n_levels: int, label_x: float | None = None) -> None:
    """Contours of the time to capture [s]; labels placed by matplotlib, or on the column ``x = label_x`` [m]
    (away from the surfaces at the lens's sides, where labels would sit on the barrier)."""
    lv = _levels(values, n_levels)
    if lv is None or lv.size == 0:
        return
    cs = ax.contour(xs, ys, values, levels=lv, colors=VALUE_LINES, linewidths=0.8, zorder=2)
    manual = None
    if label_x is not None:
        col = values[:, int(np.argmin(np.abs(xs - label_x)))]
        manual = []
        top = np.nanmax(col) - 0.5 * (lv[1] - lv[0] if lv.size > 1 else 0.0)  # no label squeezed into the tip
        for v in lv[lv < top]:  # the first crossing of each level going up the column
            k = np.nonzero(np.isfinite(col[:-1]) & np.isfinite(col[1:]) & ((col[:-1] - v) * (col[1:] - v) <= 0))[0]
            if k.size:
                manual.append((label_x, float(ys[k[0]])))
    ax.clabel(cs, fmt="%g s", fontsize=8 if manual else 7, inline=True, inline_spacing=3, manual=manual or False)


def _frame(ax, xlim, ylim, title: str) -> None:
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (evader to the DDR's right)")
    ax.set_ylabel("y [m] (along the DDR's heading)")
    ax.set_title(title, fontsize=10)


def _legend(fig, slot, ax, present) -> None:
    """Every line of ``ax`` and a patch per region ``present``, in the strip axes ``slot``."""
    from matplotlib.patches import Patch
    handles, _ = ax.get_legend_handles_labels()
    handles += [Patch(facecolor=REGION_COLORS[r], edgecolor="0.5", label=REGION_LABELS[r]) for r in present]
    slot.axis("off")
    slot.legend(handles=handles, loc="upper left", fontsize=8, frameon=False, borderaxespad=0.0)


def partition_figure(params, extent: float | None = None, n: int = 90, title: str | None = None, progress=None):
    """The partition figure for ``params`` (:class:`~controller.params.CaptureParams`), not saved.

    ``extent`` [m] is the half width of the square (default ``1.6 max(y_c, 2 l)``; where the
    barrier splits the space ``1.3`` times the barrier's reach), ``n`` grid points per half side.
    ``progress(done, total)`` follows the classification of the grid. Returns the figure.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ddr_pursuit.controller.capture import CaptureGame

    g = CaptureGame(params)
    p = g.params
    split = g.barrier_splits_space
    if extent is not None:
        E = float(extent)
    else:
        E = 1.3 * max(lens_box(g)[1][1], 1.5 * p.l) if split else 1.6 * max(p.y_c, 2.0 * p.l)
    from matplotlib.layout_engine import ConstrainedLayoutEngine
    fig = plt.figure(figsize=(13.5, 7.2) if split else (10.5, 7.8), layout=ConstrainedLayoutEngine(h_pad=0.12))
    if split:
        gs = fig.add_gridspec(2, 2, width_ratios=[1.0, 0.95], height_ratios=[1.0, 0.62])
        ax, az, slot = fig.add_subplot(gs[:, 0]), fig.add_subplot(gs[0, 1]), fig.add_subplot(gs[1, 1])
    else:
        gs = fig.add_gridspec(1, 2, width_ratios=[1.0, 0.3])
        ax, az, slot = fig.add_subplot(gs[0, 0]), None, fig.add_subplot(gs[0, 1])
    zoom = lens_box(g) if split else None
    stages = 2 if split else 1
    step = None if progress is None else (lambda k, m, s=0: progress(s * m + k, stages * m))
    xs, ys, codes, vals = region_grid(g, (-E, E), (-E, E), 2 * n - 1, step)
    draw_regions(ax, xs, ys, codes)
    if not split:
        _value_contours(ax, xs, ys, vals, 12)
    draw_surfaces(ax, g, E)
    kind = "barrier splits the space" if split else "capture everywhere"
    _frame(ax, (-E, E), (-E, E), title or f"Capture partition: Vp={p.vp_max:g}, Ve={p.ve_max:g}, b={p.b:g}, "
                                          f"l={p.l:g} ({kind})")
    present = [r for k, r in enumerate(REGIONS) if (codes == k).any()]
    if split and zoom is not None:
        from matplotlib.patches import Rectangle
        (x0, x1), (y0, y1) = zoom
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="0.2", lw=1.0, ls=":", zorder=5))
        zstep = None if progress is None else (lambda k, m: progress(m + k, 2 * m))
        zx, zy, zc, zv = region_grid(g, zoom[0], zoom[1], 2 * n - 1, zstep)
        draw_regions(az, zx, zy, zc)
        _value_contours(az, zx, zy, zv, 8, label_x=0.0)
        draw_surfaces(az, g, E)
        _frame(az, zoom[0], zoom[1], "zoom on the capture region ahead (dotted box), time to capture [s]")
    _legend(fig, slot, ax, present)
    return fig


def plot_capture_partition(params, out_path, extent: float | None = None, n: int = 90, title: str | None = None,
                           progress=None):
    """Draw the partition for ``params`` to ``out_path`` (PNG, atomically); see :func:`partition_figure`.
    Returns the matplotlib figure (closed)."""
    fig = partition_figure(params, extent, n, title, progress)
    save_png(fig, out_path, dpi=110)
    return fig
