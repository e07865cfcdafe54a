"""Layers point one way (docs/architecture.md): controller <- bridge <- runtime <- sim, and the
workshop (``tools/``) above them all. Checked on every import statement, function-level ones
included, on the files where they physically live (``ddr_pursuit/<layer>/``)."""
import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PKG = ROOT / "ddr_pursuit"
#: layer -> the layers it may not import (everything above it)
FORBIDDEN = {
    "controller": ("bridge", "runtime", "sim", "tools"),
    "bridge": ("runtime", "sim", "tools"),
    "runtime": ("sim", "tools"),
    "sim": ("tools",),
}
#: short names that would load a second copy of a module (the top-level links)
SHORT = ("controller", "bridge", "sim", "runtime")


def _imports(path: pathlib.Path):
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.lineno, node.module


def _layer(module: str) -> str:
    """The project layer a module name belongs to (``ddr_pursuit.sim.x`` -> ``sim``), else its top name."""
    parts = module.split(".")
    return parts[1] if parts[0] == "ddr_pursuit" and len(parts) > 1 else parts[0]


def _offences(package: str, root: pathlib.Path = PKG) -> list[str]:
    return [f"{p.relative_to(root)}:{line} imports {name}"
            for p in sorted((root / package).rglob("*.py"))
            for line, name in _imports(p)
            if _layer(name) in FORBIDDEN[package] or name.split(".")[0] in SHORT]


def test_layer_names_see_through_the_package():
    assert [_layer(m) for m in ("ddr_pursuit.runtime.cli", "ddr_pursuit.sim", "numpy.linalg", "ddr_pursuit",
                                "tools.bench_robust")] == ["runtime", "sim", "numpy", "ddr_pursuit", "tools"]


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_module_imports_a_layer_above_it(package):
    bad = _offences(package)
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("planted,layer", [("from ddr_pursuit.sim.plant import DDRPlant", "runtime"),
                                           ("import ddr_pursuit.runtime.cli", "bridge"),
                                           ("from controller.params import RobotParams", "sim"),
                                           ("from tools.bench_robust import main", "sim")])
def test_a_planted_upward_import_is_caught(tmp_path, planted, layer):
    (tmp_path / layer).mkdir()
    (tmp_path / layer / "m.py").write_text(f"def f():\n    {planted}\n")
    assert _offences(layer, tmp_path) == [f"{layer}/m.py:2 imports {planted.split()[1]}"]


def test_the_top_level_folders_are_links_into_the_package():
    for name in ("controller", "bridge", "sim"):
        link = ROOT / name
        assert link.is_symlink() and link.resolve() == (PKG / name).resolve(), name


@pytest.mark.parametrize("short", ["controller", "bridge", "sim"])
def test_a_short_name_import_is_refused(short):
    """One module, one name: ``import controller`` from the checkout's root would be a second copy."""
    r = subprocess.run([sys.executable, "-c", f"import {short}"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 1 and f"import ddr_pursuit.{short}, not {short}" in r.stderr


def test_every_module_imports_alone_in_a_fresh_interpreter():
    """No import cycle hides behind import order (``sim.best_response`` once needed ``sim.runner`` first)."""
    mods = sorted(".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
                  for p in PKG.rglob("*.py") if p.name != "__main__.py")
    code = ("import importlib, sys\nbad = []\nfor m in sys.argv[1:]:\n"
            "    for k in [k for k in sys.modules if k.startswith('ddr_pursuit')]: del sys.modules[k]\n"
            "    try:\n        importlib.import_module(m)\n"
            "    except Exception as e:\n        bad.append(f'{m}: {type(e).__name__}: {e}')\n"
            "print('\\n'.join(bad)); sys.exit(1 if bad else 0)\n")
    r = subprocess.run([sys.executable, "-c", code, *mods], cwd=ROOT, capture_output=True, text=True,
                       env={"MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stdout + r.stderr
    assert len(mods) > 100


def test_a_robot_run_never_imports_the_simulator():
    """A CAN, MAVLink or ROS 2 run on a real robot composes without loading ddr_pursuit.sim."""
    code = ("import sys\nimport ddr_pursuit.runtime.commands.run, ddr_pursuit.runtime.session_run\n"
            "import ddr_pursuit.runtime.can, ddr_pursuit.runtime.mavlink, ddr_pursuit.runtime.ros2\n"
            "import ddr_pursuit.runtime.robotfile, ddr_pursuit.runtime.bringup\n"
            "from ddr_pursuit.runtime.targets import TARGETS\n"
            "for n in ('udp', 'mavlink', 'python'): TARGETS.load(n)\n"
            "print([m for m in sys.modules if m.startswith('ddr_pursuit.sim')])\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"
