"""The run/sim figure and the partition figure read well: legends never over data or the caption,
one palette for the regions, a wheel-speed panel, the Ve = 0.787 value labels apart."""
from __future__ import annotations

import itertools

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import QuadMesh  # noqa: E402

from ddr_pursuit.controller.params import CaptureParams  # noqa: E402
from ddr_pursuit.runtime.plots import palette  # noqa: E402
from ddr_pursuit.runtime.plots.partition_capture import partition_figure  # noqa: E402
from ddr_pursuit.runtime.plots.result import result_figure  # noqa: E402
from ddr_pursuit.sim import runner  # noqa: E402
from ddr_pursuit.sim.scenarios import custom  # noqa: E402


def _capture_run():
    sc = custom("capture", vp=1.0, ve=0.5, b=1.0, l=1.0, x=1.5, y=1.8, evader="capture-optimal", duration=4.0)
    return runner.run_with_baselines(sc, dt=0.02)


@pytest.fixture(scope="module")
def capture_fig():
    res, base = _capture_run()
    fig = result_figure(res, base, runner.games_for(res.scenario))
    fig.canvas.draw()
    yield fig, res
    plt.close(fig)


def _data_axes(fig):
    return [a for a in fig.axes if a.axison]


def _legends(fig):
    return [a.get_legend() for a in fig.axes if a.get_legend() is not None]


def _overlap(b1, b2) -> bool:
    """Strict overlap of two display bboxes (touching edges do not count) [px]."""
    return b1.x0 < b2.x1 - 0.5 and b2.x0 < b1.x1 - 0.5 and b1.y0 < b2.y1 - 0.5 and b2.y0 < b1.y1 - 0.5


def _assert_legends_clear(fig):
    r = fig.canvas.get_renderer()
    legends = _legends(fig)
    assert legends, "the figure has legends"
    data = _data_axes(fig)
    for lg in legends:
        assert not lg.axes.axison, "a legend sits in a strip of its own, not on a data axes"
        box = lg.get_window_extent(r)
        for ax in data:
            assert not _overlap(box, ax.get_window_extent(r)), f"legend over the axes {ax.get_title()!r}"
            for line in ax.get_lines():  # and over no line drawn outside its axes (clipping off)
                if line.get_visible() and not line.get_clip_on() and len(line.get_xdata()):
                    assert not _overlap(box, line.get_window_extent(r))
        if fig._suptitle is not None:
            assert not _overlap(box, fig._suptitle.get_window_extent(r)), "legend over the caption"


def test_run_plot_legends_cover_neither_data_nor_caption(capture_fig):
    fig, _ = capture_fig
    _assert_legends_clear(fig)


def test_the_overlap_check_catches_a_legend_inside_the_axes(capture_fig):
    fig, _ = capture_fig
    ax = _data_axes(fig)[0]
    ax.legend(["x"], loc="center")  # the old layout: a legend on the data
    fig.canvas.draw()
    try:
        with pytest.raises(AssertionError):
            _assert_legends_clear(fig)
    finally:
        ax.get_legend().remove()
        fig.canvas.draw()


def test_run_plot_has_a_wheel_speed_panel(capture_fig):
    fig, res = capture_fig
    lines = {ln.get_label(): ln for ax in fig.axes for ln in ax.get_lines()}
    left, right = lines["left wheel [rad/s]"], lines["right wheel [rad/s]"]
    np.testing.assert_array_equal(left.get_xdata(), res.col("t"))
    np.testing.assert_array_equal(left.get_ydata(), res.col("wl"))
    np.testing.assert_array_equal(right.get_ydata(), res.col("wr"))
    assert left.axes.get_ylabel() == "wheel speed [rad/s]" and left.axes.get_xlabel() == "t [s]"


def _mesh_colors(ax) -> list:
    meshes = [c for c in ax.collections if isinstance(c, QuadMesh)]
    assert len(meshes) == 1
    cmap = meshes[0].get_cmap()
    return [tuple(np.round(cmap(k / (cmap.N - 1)), 4)) for k in range(cmap.N)]


def test_run_plot_and_partition_plot_share_the_region_colours(capture_fig):
    fig, res = capture_fig
    reduced = next(a for a in fig.axes if a.get_title().startswith("reduced space"))
    part = partition_figure(res.scenario.params, n=20)
    try:
        main = part.axes[0]
        assert _mesh_colors(reduced) == _mesh_colors(main)
    finally:
        plt.close(part)
    want = [tuple(np.round(matplotlib.colors.to_rgba(palette.REGION_COLORS[r]), 4)) for r in palette.REGIONS]
    assert _mesh_colors(reduced)[:4] == want
    # the time panel's region background uses the same fills
    spans = {tuple(np.round(p.get_facecolor(), 4)) for a in fig.axes for p in a.patches
             if a.get_xlabel() == "t [s]"}
    assert spans and spans <= set(want)


@pytest.mark.parametrize("ve", [0.5, 0.787])
def test_partition_legend_in_its_own_strip(ve):
    fig = partition_figure(CaptureParams(1.0, ve, 1.0, 1.0), n=25)
    try:
        fig.canvas.draw()
        _assert_legends_clear(fig)
    finally:
        plt.close(fig)


def test_ve0787_value_labels_are_legible():
    """The fast-evader example: the value lives in a thin lens; its contour labels must not pile up."""
    fig = partition_figure(CaptureParams(1.0, 0.787, 1.0, 1.0), n=40)
    try:
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        zoom = next(a for a in fig.axes if a.get_title().startswith("zoom"))
        labels = [t for t in zoom.texts if t.get_text().endswith(" s")]
        assert len(labels) >= 4, [t.get_text() for t in labels]
        boxes = [t.get_window_extent(r) for t in labels]
        for a, b in itertools.combinations(boxes, 2):
            assert not _overlap(a, b), "two value labels on top of each other"
        inside = zoom.get_window_extent(r)
        assert all(inside.x0 <= b.x0 and b.x1 <= inside.x1 and inside.y0 <= b.y0 and b.y1 <= inside.y1 for b in boxes)
        # the zoom magnifies the capture region: many times its share of the main panel
        def share(ax):
            codes = next(c for c in ax.collections if isinstance(c, QuadMesh)).get_array()
            return np.mean(codes == palette.REGION_CODE["I"])
        assert share(zoom) > 4 * share(fig.axes[0]) > 0
    finally:
        plt.close(fig)


def test_partition_progress_reaches_the_end():
    seen = []
    fig = partition_figure(CaptureParams(1.0, 0.787, 1.0, 1.0), n=10, progress=lambda k, m: seen.append((k, m)))
    plt.close(fig)
    assert seen[-1][0] == seen[-1][1] and all(a[0] <= b[0] for a, b in zip(seen, seen[1:]))


def test_band_partition_legend_off_the_shading():
    from ddr_pursuit.controller.params import BandParams
    from ddr_pursuit.runtime.plots.partition_band import band_partition_figure
    fig = band_partition_figure(BandParams(1.0, 0.4, 0.25, 0.25, 1.0), n_L=30, n_delta=37)
    try:
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        ax = fig.axes[0]
        box = ax.get_legend().get_window_extent(r)
        for a in fig.axes:  # the axes and its colour bar
            assert not _overlap(box, a.get_window_extent(r))
    finally:
        plt.close(fig)
