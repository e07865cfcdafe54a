"""The chapter-6 plot and benchmark helpers run and produce their outputs."""
import json

from ddr_pursuit.controller.params import CaptureParams


def test_plot_capture_partition_writes_a_png(tmp_path):
    from ddr_pursuit.runtime.plots.partition_capture import plot_capture_partition
    for ve in (0.5, 0.787):
        out = tmp_path / f"part_{ve}.png"
        plot_capture_partition(CaptureParams(1.0, ve, 1.0, 1.0), out, n=25)
        data = out.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_partition_command_draws_the_capture_partition(tmp_path, capsys):
    from ddr_pursuit.runtime.cli import main
    out = tmp_path / "p.png"
    assert main(["partition", "--game", "capture", "--ve", "0.5", "--extent", "3", "--out", str(out)]) == 0
    assert out.exists()


def test_bench_policy_reports_both_medians_and_their_ratio(capsys):
    from tools import bench_policy
    assert bench_policy.main(["--rounds", "1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("table_lookup_median_ns", "exact_classify_median_ns", "ratio_exact_over_table", "python"):
        assert k in d
    assert d["table_lookup_median_ns"] > 0 and d["ratio_exact_over_table"] > 0
