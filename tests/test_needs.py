"""``needs.need``: an optional test dependency skips on a developer's machine and fails under CI."""
import pytest
from needs import need

MISSING = "ddr_no_such_module_for_the_test"


def test_a_missing_module_skips_outside_ci(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception):
        need(MISSING)


def test_a_missing_module_is_an_error_naming_it_under_ci(monkeypatch):
    monkeypatch.setenv("CI", "true")
    with pytest.raises(ImportError, match=f"CI=true: {MISSING} is a dev-extra dependency"):
        need(MISSING)


def test_a_present_module_is_returned_either_way(monkeypatch):
    import json
    for ci in ("true", ""):
        monkeypatch.setenv("CI", ci)
        assert need("json") is json
