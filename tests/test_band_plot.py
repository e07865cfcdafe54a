"""ddr_pursuit.runtime.plots.partition_band: Fig. 4.1 grid agrees with BandGame.M and the PNG is written."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ddr_pursuit.controller.band import BandGame
from ddr_pursuit.controller.params import BandParams
from ddr_pursuit.runtime.plots.partition_band import band_partition_grid, plot_band_partition


def test_grid_matches_band_game_and_its_zero_set_is_delta_star():
    p = BandParams(1.0, 0.5, 1.0, 1.05, 2.0)
    g = BandGame(p)
    LL, DD, M = band_partition_grid(p, 4.0, n_L=40, n_delta=73)
    for i, j in [(0, 0), (10, 5), (36, 39), (72, 20), (50, 11)]:
        assert M[i, j] == pytest.approx(g.M(LL[i, j], DD[i, j]), abs=1e-12)
    assert LL.min() == pytest.approx(0.5 * g.L_o_star(clamped=False)) and LL.max() == 4.0
    col = np.argmin(np.abs(LL[0] - 2.0))
    L = LL[0, col]
    d = DD[:, col]
    inside = d[(M[:, col] < 0) & (d >= 0) & (d <= math.pi / 2)]
    assert inside.max() == pytest.approx(g.delta_star(L), abs=2 * math.pi / 72)


def test_plot_writes_a_png(tmp_path):
    out = tmp_path / "band.png"
    assert plot_band_partition(BandParams(1.0, 0.5, 1.0, 1.05, 2.0), str(out), extent=3.0, n_L=30, n_delta=37) == str(out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_extent_is_rejected():
    with pytest.raises(ValueError, match="L_max"):
        band_partition_grid(BandParams(1.0, 0.5, 1.0, 1.05, 2.0), 0.5)
