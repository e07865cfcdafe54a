"""A user's own evader through ``--evader path/to/file.py:ClassName`` (sim.user_evader)."""
import json
import os

import pytest

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.runtime.cli import main
from ddr_pursuit.sim import runner, scenarios
from ddr_pursuit.sim.evaders import EvaderContext, make_evader
from ddr_pursuit.sim.user_evader import is_user_spec, load_user_evader

HERE = os.path.dirname(__file__)
SPEC = os.path.join(HERE, "user_evader_example.py") + ":Circler"


def test_spec_form_is_file_dot_py_colon_class():
    assert is_user_spec("a/b.py:C") and is_user_spec("x.py:Y")
    assert not is_user_spec("capture-optimal") and not is_user_spec("a/b.py") and not is_user_spec("a/b.txt:C")
    assert not is_user_spec("a/b.py:")


def test_user_class_plays_a_capture_run_and_is_caught():
    sc = scenarios.get("capture-default")
    r = runner.run(sc, evader=SPEC, evader_options={"period": 4.0})
    assert r.outcome == "captured"
    assert ("evader" in {w for _, w, _ in r.events}) and any(m == "circling" for _, w, m in r.events if w == "evader")


def test_user_evader_from_the_cli(capsys):
    assert main(["sim", "fig6.13", "--evader", SPEC, "--json", "--no-baselines"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["evader"] == SPEC and s["outcome"] == "captured"


@pytest.mark.parametrize("spec, words", [
    ("no/such/file.py:Circler", "no such file"),
    (os.path.join(HERE, "user_evader_example.py") + ":Missing", "no class 'Missing'"),
    (os.path.join(HERE, "user_evader_example.py") + ":NoVelocity", "no velocity"),
    (os.path.join(HERE, "conftest_missing_dir", "x.py") + ":A", "no such file"),
])
def test_bad_file_or_class_is_one_line_and_exit_2(spec, words, capsys):
    with pytest.raises(ParameterError, match=words.split("'")[0]):
        load_user_evader(spec)
    assert main(["sim", "fig6.13", "--evader", spec, "--no-baselines"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and words in err


def test_a_file_that_fails_to_import_is_a_parameter_error(tmp_path):
    bad = tmp_path / "broken.py"
    bad.write_text("raise RuntimeError('boom')\n")
    with pytest.raises(ParameterError, match="cannot load.*RuntimeError: boom"):
        load_user_evader(f"{bad}:X")


def test_bad_options_of_a_user_class_are_a_parameter_error():
    ctx = EvaderContext(0.5, 1.0, 1.0, 1.0)
    with pytest.raises(ParameterError, match="bad options"):
        make_evader(SPEC, ctx, nope=1)
