"""``ddr-pursuit run``: the CAN path end to end, bad input, halts, and the MAVLink hand-off."""
import json
import uuid

import pytest

from ddr_pursuit.runtime.cli import main


def _vbus():
    return f"virtual:cli-{uuid.uuid4().hex[:8]}"


def test_run_sil_json_summary_and_plot(tmp_path, capsys):
    png = tmp_path / "run.png"
    rc = main(["run", "--sil", "--can", _vbus(), "--sim-time", "--scenario", "fig6.13", "--evader", "flee",
               "--seconds", "6", "--json", "--plot", str(png)])
    out = capsys.readouterr().out
    assert rc == 0
    s = json.loads(out)
    for k in ("scenario", "outcome", "time", "capture_time", "predicted_time_to_capture", "min_distance",
              "final_distance", "switches"):
        assert k in s
    assert s["outcome"] == "captured" and s["scenario"] == "fig6.13" and s["drive"] == "odrive"
    b = s["bus"]
    assert b["tx"] > 0 and b["rx"] > 0 and 0 < b["bus_load"] < 1 and b["ignored_unknown"] == 0
    assert png.exists() and png.stat().st_size > 10_000 and s["plot"] == str(png)


def test_run_sil_default_plot_creates_its_own_out_folder(tmp_path, monkeypatch, capsys):
    # the README's first command on a fresh clone, where out/ does not exist yet
    monkeypatch.chdir(tmp_path)
    rc = main(["run", "--sil", "--can", _vbus(), "--sim-time", "--scenario", "fig3.8", "--seconds", "0.5", "--json"])
    s = json.loads(capsys.readouterr().out)
    assert rc == 0 and s["plot"] == "out/run-sil.png"
    assert (tmp_path / "out" / "run-sil.png").stat().st_size > 10_000


def test_run_sil_human_summary_cia402(capsys):
    rc = main(["run", "--sil", "--can", _vbus(), "--drive", "cia402", "--sim-time", "--scenario", "fig3.8",
               "--seconds", "1", "--no-plot"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "fig3.8 over CAN" in out and "cia402 nodes 1,2" in out and "bus:" in out and "load" in out


def test_no_drives_answering_halts_with_exit_1(capsys):
    rc = main(["run", "--can", _vbus(), "--arm-timeout", "0.2", "--seconds", "1", "--scenario", "fig3.8"])
    out = capsys.readouterr().out
    assert rc == 1 and "HALTED: arming timed out" in out


@pytest.mark.parametrize("argv", [
    ["run"],
    ["run", "--can", "nosuch:x", "--sil"],
    ["run", "--can", "vcan0", "--sil"],
    ["run", "--sil", "--drop", "1.5"],
    ["run", "--can", "virtual:x", "--drop", "0.1"],
    ["run", "--sil", "--nodes", "1,1"],
    ["run", "--sil", "--drive", "cia402", "--nodes", "0,1"],
    ["run", "--sil", "--scenario", "no-such-scenario"],
    ["run", "--sil", "--rate", "nan"],
    ["run", "--can", "socketcan:ddrnosuch0"],
])
def test_bad_input_exits_2_with_one_line(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err


def test_mavlink_path_is_handed_to_the_runtime_as_typed_options(monkeypatch):
    import ddr_pursuit.runtime as rt
    from ddr_pursuit.runtime.session_run import RunOutcome
    seen = {}

    def fake_run(opts, **kw):
        seen["opts"] = opts
        return RunOutcome({"error": "not run", "transport": "mavlink"}, None, 0)
    monkeypatch.setattr(rt, "run", fake_run)
    assert main(["run", "--sil", "--mavlink", "udpin:127.0.0.1:14999", "--target-sysid", "3", "--seconds", "2"]) == 0
    o = seen["opts"]
    assert o.transport == "mavlink" and o.mavlink.url == "udpin:127.0.0.1:14999" and o.mavlink.target_sysid == 3
    assert o.sil and o.seconds == 2.0


def test_can_and_mavlink_exclude_each_other(capsys):
    assert main(["run", "--can", "virtual:x", "--mavlink", "udpin:127.0.0.1:14999"]) == 2
