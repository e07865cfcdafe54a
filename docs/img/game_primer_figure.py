"""Draw docs/img/game-primer.png, the picture of docs/game-primer.md.

Three panels: (a) the robot, the target and the robot's frame in the plane;
(b) the reduced space (the target seen from the robot) cut into regions I-III
by the library's own classifier, for Vp = 1, Ve = 0.5, b = l = 1 [m, m/s];
(c) the same for Ve = 0.9, where the barrier closes and the target escapes
from most starts. Run from the repository's root (needs the [plot] extra)::

    .venv/bin/python docs/img/game_primer_figure.py
"""
from __future__ import annotations

import math
import os

import numpy as np

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "game-primer.png")
#: region -> (code, colour); the colours of ddr_pursuit/runtime/plots/partition_capture.py
REGIONS = {"I": (0, "#bfe3f7"), "II": (1, "#fff2b3"), "III": (2, "#c9ecc4"), "escape": (3, "#f4c6c6"),
           "captured": (4, "#ffffff")}


def classify_grid(vp: float, ve: float, b: float, l: float, extent: float, n: int):
    """Region codes on an n x n grid of the first quadrant [0, extent]^2 [m], mirrored to all four."""
    from ddr_pursuit.controller.capture import CaptureGame
    from ddr_pursuit.controller.params import CaptureParams
    g = CaptureGame(CaptureParams(vp_max=vp, ve_max=ve, b=b, l=l))
    c = np.linspace(0.0, extent, n)
    reg = np.full((n, n), REGIONS["captured"][0], dtype=int)
    for j, y in enumerate(c):
        for i, x in enumerate(c):
            if x * x + y * y > l * l:
                reg[j, i] = REGIONS[g.classify(x, max(y, 1e-9)).region][0]
    full = np.concatenate([-c[:0:-1], c])
    grid = np.block([[reg[:0:-1, :0:-1], reg[:0:-1, :]], [reg[:, :0:-1], reg]])
    return full, grid, g.params


def draw_plane(ax) -> None:
    """Panel (a): the robot (two wheels 2b apart), its capture circle l and a target with its velocity."""
    from matplotlib.patches import Circle, FancyArrow, Rectangle
    b, l = 0.5, 1.0
    ax.add_patch(Circle((0, 0), l, fill=False, ls="--", color="k"))
    ax.add_patch(Rectangle((-b, -0.35), 2 * b, 0.7, color="0.8"))
    for sx in (-1, 1):
        ax.add_patch(Rectangle((sx * b - 0.06, -0.2), 0.12, 0.4, color="k"))
    ax.add_patch(FancyArrow(0, 0, 0, 1.9, width=0.02, color="navy", length_includes_head=True))
    ax.add_patch(FancyArrow(0, 0, 1.9, 0, width=0.02, color="navy", length_includes_head=True))
    ax.text(0.08, 1.85, "y: the robot's heading", color="navy", fontsize=8)
    ax.text(1.55, 0.1, "x: its right", color="navy", fontsize=8)
    ex, ey = 1.3, 1.3
    ax.plot([ex], [ey], "o", color="crimson", ms=9)
    ax.add_patch(FancyArrow(ex, ey, 0.45, 0.35, width=0.02, color="crimson", length_includes_head=True))
    ax.text(1.05, 0.55, "target (x, y):\nany direction,\nspeed <= Ve", color="crimson", fontsize=8)
    ax.annotate("", xy=(b, -0.45), xytext=(-b, -0.45), arrowprops=dict(arrowstyle="<->"))
    ax.text(-0.25, -0.68, "2b (track)", fontsize=8)
    ax.annotate("", xy=(-l * math.sin(0.8), -l * math.cos(0.8)), xytext=(0, 0), arrowprops=dict(arrowstyle="->"))
    ax.text(-0.75, -0.45, "l", fontsize=10)
    ax.text(-2.3, -2.2, "wheels: rim speeds in [-Vp, Vp];\nthe robot cannot move sideways", fontsize=8)
    ax.set_xlim(-2.4, 2.4)
    ax.set_ylim(-2.4, 2.4)
    ax.set_aspect("equal")
    ax.set_title("(a) the robot and the target", fontsize=10)
    ax.set_xticks([])
    ax.set_yticks([])


def draw_partition(ax, ve: float, labels: list, title: str, extent: float = 3.0, n: int = 90) -> None:
    """Panels (b), (c): the regions of the reduced space for Vp = 1, b = l = 1 and ``ve`` [m/s]."""
    from matplotlib.colors import ListedColormap
    full, grid, p = classify_grid(1.0, ve, 1.0, 1.0, extent, n)
    cmap = ListedColormap([REGIONS[k][1] for k in ("I", "II", "III", "escape", "captured")])
    ax.pcolormesh(full, full, grid, cmap=cmap, vmin=-0.5, vmax=4.5, shading="nearest")
    th = np.linspace(0, 2 * math.pi, 361)
    ax.plot(np.sin(th), np.cos(th), "k", lw=1.2)
    ax.plot([-extent, -1], [0, 0], "k", lw=2.5)
    ax.plot([1, extent], [0, 0], "k", lw=2.5)
    if not p.ve_max / p.vp_max > 0.7862:
        ax.plot([0, 0], [p.y_c, extent], color="navy", lw=3)
        ax.plot([0, 0], [-p.y_c, -extent], color="navy", lw=3)
    for x, y, text, at in labels:  # a label at (x, y), with an arrow to ``at`` if given
        ax.annotate(text, xy=at or (x, y), xytext=(x, y), fontsize=8, ha="center", va="center",
                    bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.6", alpha=0.9),
                    arrowprops=dict(arrowstyle="->", color="0.2") if at else None)
    ax.set_xlim(-extent, extent)
    ax.set_ylim(-extent, extent)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (target to the robot's right)", fontsize=8)
    ax.set_ylabel("y [m] (ahead of the robot)", fontsize=8)
    ax.set_title(title, fontsize=10)


def main() -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.2), layout="constrained")
    draw_plane(axes[0])
    draw_partition(axes[1], 0.5, [(-1.9, 2.5, "I: drive straight\nat it", (0, 1.5)),
                                  (1.9, 1.45, "II: turn,\nthen straight", (1.1, 0.9)),
                                  (2.0, 2.5, "III: onto the US,\nthen along it", None),
                                  (0.9, 2.75, "US", (0.05, 2.6)), (-1.9, 1.05, "TS", (-0.28, 1.6)),
                                  (2.3, 0.35, "DS", (2.3, 0.03)), (0, 0, "captured\n(within l)", None)],
                   "(b) capture from every start: Vp = 1, Ve = 0.5, b = l = 1")
    draw_partition(axes[2], 0.9, [(0, 0, "captured\n(within l)", None),
                                  (1.8, 2.2, "escape: the target\nkeeps away for ever", None),
                                  (-1.6, 1.9, "I: a thin lens,\ncaught from here", (0, 1.05)),
                                  (1.8, -1.6, "the barrier closes\non the robot's axis", (0.2, -1.05))],
                   "(c) the barrier closes: Ve = 0.9")
    fig.savefig(OUT, dpi=90)
    return OUT


if __name__ == "__main__":
    print(main())
