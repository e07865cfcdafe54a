"""The wheel: one import package (``ddr_pursuit``), built, installed in a fresh venv, run outside the repository.

A companion computer has other Python packages; a distribution that installs top-level modules named
``tools`` or ``sim`` breaks them (or is broken by them). These tests build the wheel from a copy of the
source tree, install it with no network into a new virtual environment and run the console script from a
directory that is not the repository.
"""
from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: short names of the package's layers: importing one loads a second copy of a module
TOP = ("controller", "bridge", "sim", "runtime")
SKIP_DIRS = {".venv", ".git", "out", "build", "__pycache__", ".hypothesis", ".pytest_cache"}


def _py_files():
    for p in ROOT.rglob("*.py"):
        rel = p.relative_to(ROOT)
        if not SKIP_DIRS.intersection(rel.parts) and not p.name.startswith(".") and not (ROOT / rel.parts[0]).is_symlink():
            yield p


def test_no_module_imports_a_generic_top_level_name():
    """Every import of the project's code goes through ``ddr_pursuit.`` (else a module is loaded twice)."""
    bad = []
    for p in _py_files():
        for node in ast.walk(ast.parse(p.read_text(), str(p))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module
                     else [])
            bad += [f"{p.relative_to(ROOT)}:{node.lineno}: {n}" for n in names if n.split(".")[0] in TOP]
    assert not bad, "imports without the ddr_pursuit. prefix:\n" + "\n".join(bad)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel built (no build isolation, no network) from a copy of the working tree."""
    src = tmp_path_factory.mktemp("src") / "ddr-pursuit"
    shutil.copytree(ROOT, src, symlinks=True, ignore=shutil.ignore_patterns(*SKIP_DIRS, "*.egg-info"))
    dist = tmp_path_factory.mktemp("dist")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index",
                        "-q", "-w", str(dist), str(src)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    (whl,) = dist.glob("ddr_pursuit-*.whl")
    return whl


@pytest.mark.slow
def test_wheel_holds_one_import_package_with_every_module_and_data_file(wheel):
    """The product, whole, and nothing of the workshop (tools/), the tests or conftest.py."""
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"ddr_pursuit"}
    want = {p.relative_to(ROOT).as_posix() for p in _py_files() if p.relative_to(ROOT).parts[0] == "ddr_pursuit"}
    assert want - set(names) == set()
    assert not [n for n in names if n.endswith(".py") and n not in want]  # no workshop, no test, no conftest
    assert "ddr_pursuit/py.typed" in names
    for data in ("ddr_pursuit/bridge/can/odrive_cansimple.dbc", "ddr_pursuit/bridge/can/cia402_drive.eds"):
        assert data in names
    entry = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    assert "ddr-pursuit = ddr_pursuit.runtime.cli:main" in entry


@pytest.mark.slow
def test_wheel_installs_in_a_fresh_venv_and_runs_outside_the_repository(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = env_dir / "bin" / "python"
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    # The dependencies (numpy, python-can, ...) come from the test's own environment, appended after the
    # fresh venv's site-packages: a plain path entry, so that environment's editable hook is not run.
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    (Path(site) / "deps-from-test-env.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["MPLBACKEND"] = "Agg"

    def run(*argv):
        return subprocess.run(argv, cwd=elsewhere, env=env, capture_output=True, text=True, timeout=300)

    probe = run(str(py), "-c", "import ddr_pursuit.runtime.cli as c, importlib.util as u; print(c.__file__); "
                "print([n for n in ('controller', 'bridge', 'sim', 'runtime', 'tools', 'tests', 'conftest') if u.find_spec(n)])")
    assert probe.returncode == 0, probe.stderr
    where, generic = probe.stdout.splitlines()
    assert where.startswith(str(env_dir)) and generic == "[]", probe.stdout
    script = env_dir / "bin" / "ddr-pursuit"
    v = run(str(script), "--version")
    assert v.returncode == 0 and v.stdout.startswith("ddr-pursuit "), v.stdout + v.stderr
    sim = run(str(script), "sim", "fig6.10", "--json")
    assert sim.returncode == 0, sim.stderr[-2000:]
    summary = json.loads(sim.stdout)
    assert summary["outcome"] == summary["expected"] == "escaped", summary  # fig6.10: the thesis's escape
    sil = run(str(script), "run", "--sil", "--seconds", "2", "--json")
    assert sil.returncode == 0, sil.stderr[-2000:]
    run_summary = json.loads(sil.stdout)
    assert run_summary["transport"] == "can" and run_summary["bus"]["tx"] > 100, run_summary
