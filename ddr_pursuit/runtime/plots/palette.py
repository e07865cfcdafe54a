"""The one palette of every figure: regions, surfaces, players (the run/sim plot and the partition plot).

``ddr_pursuit.runtime.plots`` and ``ddr_pursuit.runtime.plots.result`` both draw from here, so a region has one colour in every
picture. Regions are pale (data and lines go on top); escape is a neutral grey, so that in a
game the evader mostly wins (Ve = 0.787) the capture regions and the value still stand out.
Names are matplotlib colour strings.
"""
from __future__ import annotations

__all__ = ["REGIONS", "REGION_COLORS", "REGION_CODE", "REGION_LABELS", "SURFACES", "PURSUER", "EVADER",
           "TRAJECTORY", "BASELINES", "LEFT_WHEEL", "RIGHT_WHEEL", "VALUE_LINES", "region_cmap"]

#: chapter-6 regions in code order (the index is the code a region grid holds)
REGIONS = ("I", "II", "III", "escape")
#: region -> fill colour: blue (I, drive straight), yellow (II), green (III), grey (escape)
REGION_COLORS = {"I": "#bcdcf5", "II": "#fff0a8", "III": "#c6eac0", "escape": "#e4e4e4"}
#: region -> code in a region grid; ``captured`` marks the capture disc (drawn white)
REGION_CODE = {"I": 0, "II": 1, "III": 2, "escape": 3, "captured": 4}
#: region -> legend text
REGION_LABELS = {"I": "region I (straight to capture)", "II": "region II", "III": "region III",
                 "escape": "escape (the evader can avoid capture)"}
#: surface -> (colour, line width [pt], line style)
SURFACES = {"BS": ("magenta", 2.0, "-"), "TS": ("red", 1.8, "-"), "US": ("navy", 3.0, "-"),
            "DS": ("black", 3.0, "-"), "II/III": ("green", 1.5, "--"), "circle": ("black", 1.5, "-")}
PURSUER, EVADER, TRAJECTORY = "tab:blue", "tab:red", "tab:orange"
#: baseline pursuer -> colour
BASELINES = {"pure-pursuit": "tab:green", "rotate-then-go": "tab:purple"}
#: wheel speed lines: dark, to read on every region's fill
LEFT_WHEEL, RIGHT_WHEEL = "#0b5f8a", "#a3361b"
#: the value (time to capture) contour lines: dark grey, legible on every region's fill
VALUE_LINES = "0.25"


def region_cmap():
    """``(ListedColormap, vmin, vmax)`` for a region-code grid (codes 0-3 as :data:`REGIONS`, 4 white)."""
    from matplotlib.colors import ListedColormap
    return ListedColormap([REGION_COLORS[r] for r in REGIONS] + ["#ffffff"]), -0.5, 4.5
