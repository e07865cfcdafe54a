"""sim/ and tools/ input checks: bad starts, unwritable outputs, bounded records (each test fails without its fix)."""
from __future__ import annotations

import pytest

from ddr_pursuit.controller.errors import StateError
from ddr_pursuit.sim import scenarios
from tools.cli import main  # the product CLI plus the workshop's check


@pytest.mark.parametrize("xy", [("0.1", "0.1"), ("0", "0"), ("1", "0")])
def test_sim_capture_start_inside_the_capture_circle_exits_2(capsys, xy):
    # README: "a state inside the capture circle exits with status 2 and one line"
    rc = main(["sim", "--game", "capture", "--vp", "1", "--ve", "0.5", "--b", "1", "--l", "1",
               "--x", xy[0], "--y", xy[1], "--json"])
    out, err = capsys.readouterr()
    assert rc == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and "capture circle" in err


def test_custom_capture_inside_circle_raises_state_error():
    with pytest.raises(StateError):
        scenarios.custom("capture", vp=1.0, ve=0.5, b=0.25, l=0.5, x=0.3, y=-0.2)
    sc = scenarios.custom("capture", vp=1.0, ve=0.5, b=0.25, l=0.5, x=2.0, y=-1.0)
    assert sc.evader_xy == (-1.0, -2.0)


def test_unwritable_output_path_exits_2_with_one_line(capsys, tmp_path):
    # a file where a directory should be: the plot cannot be written -> bad input, not a traceback
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc = main(["sim", "fig6.13", "--no-baselines", "--plot", str(blocker / "sub" / "p.png")])
    out, err = capsys.readouterr()
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and "error" in err


def test_sim_duration_too_long_for_the_preallocated_record_exits_2(capsys):
    # 1e12 s at 100 Hz used to try to allocate petabytes (numpy MemoryError traceback)
    rc = main(["sim", "fig6.13", "--no-baselines", "--duration", "1e12"])
    _, err = capsys.readouterr()
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and "(0, 3600] s" in err  # refused at parse time, bound named


def test_runner_rejects_too_many_steps_and_bad_duration():
    from ddr_pursuit.controller.errors import ParameterError
    from ddr_pursuit.sim import runner
    sc = scenarios.get("fig6.13")
    with pytest.raises(ParameterError):
        runner.run(sc, dt=1e-9)
    with pytest.raises(ParameterError):
        runner.run(sc, duration=-1.0)


def test_check_capture_with_one_grid_cannot_claim_agreement(capsys):
    # --refine 1: no error estimate -> every point's error was inf -> "agreement: yes", exit 0
    import json
    rc = main(["check", "capture", "--vp", "1", "--ve", "0.5", "--b", "1", "--l", "1",
               "--h", "0.3", "--refine", "1", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 1
    assert out["agree"] is False
