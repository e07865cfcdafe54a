"""Fig. 4.1 / B.1: sign of ``M(L, delta)`` (4.7) over the ``(L, delta)`` plane, with ``delta*(L)``."""
from __future__ import annotations

import math

import numpy as np

from ddr_pursuit.controller.band import BandGame
from ddr_pursuit.controller.params import BandParams
from ddr_pursuit.runtime.files import save_png

__all__ = ["band_partition_grid", "plot_band_partition", "band_partition_figure"]


def band_partition_grid(params: BandParams, L_max: float | None = None, n_L: int = 300,
                        n_delta: int = 361) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(L [m], delta [rad], M [m/s])`` on a grid, ``delta`` in ``[-pi, pi]``.

    ``L`` runs from ``min(b, L_o*/2)`` (unclamped ``L_o*``, so the tip of ``delta*`` shows
    even when it lies inside the robot) to ``L_max``.

    ``L_max`` defaults to ``max(params.L_max, 4 L_o*)``. Vectorised copy of
    :meth:`BandGame.M` (checked against it in the tests).
    """
    g = BandGame(params)
    hi = max(params.L_max, 4.0 * g.L_o_star(clamped=False), 2.0 * params.b) if L_max is None else float(L_max)
    if not (math.isfinite(hi) and hi > params.b):
        raise ValueError(f"L_max={L_max!r}: must be finite and > b={params.b!r} [m]")
    L = np.linspace(min(params.b, 0.5 * g.L_o_star(clamped=False)), hi, n_L)
    d = np.linspace(-math.pi, math.pi, n_delta)
    LL, DD = np.meshgrid(L, d)
    gam = params.b / LL
    M = params.ve_max * np.sqrt(1.0 + 2.0 * gam * np.abs(np.sin(DD)) + gam * gam) - params.vp_max * np.abs(np.cos(DD))
    return LL, DD, M


def plot_band_partition(params: BandParams, out_path: str, extent: float | None = None,
                        n_L: int = 300, n_delta: int = 361, dpi: int = 120) -> str:
    """Draw Fig. 4.1 (:func:`band_partition_figure`) to ``out_path`` (PNG, atomically) and return the path."""
    fig = band_partition_figure(params, extent, n_L, n_delta)
    save_png(fig, out_path, dpi=dpi)
    return out_path


def band_partition_figure(params: BandParams, extent: float | None = None, n_L: int = 300, n_delta: int = 361):
    """Fig. 4.1 as a matplotlib figure (not saved).

    Shaded: ``M < 0`` (the DDR controls the distance) vs ``M > 0``; bold: ``M = 0`` with
    the closed-form ``delta*(L)``; dashed: ``L_o*`` (Remark 4.2 clamp), the band
    ``[L_min, L_max]`` and the asymptote ``acos(Ve/Vp)``. ``extent`` [m] is the largest
    ``L`` drawn (default: see :func:`band_partition_grid`). Angles are drawn in degrees.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = BandGame(params)
    LL, DD, M = band_partition_grid(params, extent, n_L, n_delta)
    fig, ax = plt.subplots(figsize=(7.0, 5.8), layout="constrained")
    deg = np.degrees(DD)
    # colour scale from the feasible part L >= b; the region inside the robot saturates
    lim = float(np.max(np.abs(M[LL >= params.b]))) or 1.0
    cs = ax.contourf(LL, deg, np.clip(M, -lim, lim), levels=np.linspace(-lim, lim, 21), cmap="RdBu_r")
    fig.colorbar(cs, ax=ax, label="M(L, δ) [m/s]  (> 0: evader escapes)")
    ax.contour(LL, deg, M, levels=[0.0], colors="k", linewidths=2.5)
    Ls = LL[0]
    ds = np.degrees([g.delta_star(x) if x > g.L_o_star(clamped=False) else math.nan for x in Ls])
    for sign, off in ((1, 0), (-1, 0), (1, -180), (-1, 180)):  # the four copies of delta* (symmetry of Fig. 4.1)
        ax.plot(Ls, off + sign * ds, "y--", linewidth=1.0)
    if Ls[0] < params.b:
        ax.axvspan(Ls[0], params.b, color="0.5", alpha=0.5, label="L < b: inside the robot")
    ax.axvline(g.L_o_star(clamped=False), color="k", linestyle=":",
               label=f"L_o* = {g.L_o_star(clamped=False):.3g} m (clamped {g.L_o_star():.3g} m)")
    for v in (params.L_min, params.L_max):
        ax.axvline(v, color="g", linestyle="--", linewidth=1.0)
    ax.axhline(math.degrees(math.acos(g.rho)), color="0.4", linestyle="-.", linewidth=1.0,
               label="acos(Ve/Vp) (L → ∞)")
    ax.set_xlabel("L [m]")
    ax.set_ylabel("δ = θ − φ [deg]")
    ax.set_ylim(-180, 180)
    ax.set_title(f"Fig. 4.1: Vp={params.vp_max:g}, Ve={params.ve_max:g}, b={params.b:g} m")
    # below the axes, never over the shading (a legend strip of its own)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, fontsize=8, frameon=False)
    return fig
