"""The suite's hypothesis profiles (conftest.py): CI runs fixed examples, no profile has a deadline (issue 23, 12)."""
import os
import subprocess
import sys

from hypothesis import settings

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_SHOW = "import conftest; from hypothesis import settings as s; d = s.default; print(d.derandomize, d.deadline, " \
        "d.database is None)"


def _default(**env) -> str:
    e = {k: v for k, v in os.environ.items() if k not in ("CI", "HYPOTHESIS_PROFILE")}
    e.update(env)
    return subprocess.run([sys.executable, "-c", _SHOW], cwd=ROOT, env=e, capture_output=True, text=True,
                          timeout=60, check=True).stdout.strip()


def test_ci_draws_the_same_examples_every_run_and_has_no_deadline():
    assert _default(CI="true") == "True None True"
    ci = settings.get_profile("ci")
    assert ci.derandomize and ci.deadline is None and ci.print_blob


def test_elsewhere_examples_are_fresh_but_never_timed():
    assert _default() == "False None False"
    assert _default(HYPOTHESIS_PROFILE="ci") == "True None True"  # the CI examples, locally


def test_the_loaded_profile_is_the_one_the_environment_names():
    want = os.environ.get("HYPOTHESIS_PROFILE") or ("ci" if os.environ.get("CI") == "true" else "dev")
    assert settings.default.derandomize == settings.get_profile(want).derandomize
    assert settings.default.deadline is None
