"""Without the ``[ros2]`` extra: choosing ``ros2`` is one line and exit 2 (no cyclonedds needed to run this)."""
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CLI = [sys.executable, "-m", "ddr_pursuit.runtime.cli", "run"]


@pytest.mark.timeout(60)
def test_without_the_ros2_extra_choosing_ros2_is_one_line_and_exit_2(tmp_path):
    fake = tmp_path / "cyclonedds"
    fake.mkdir()
    (fake / "__init__.py").write_text("raise ImportError('libddsc.so: cannot open shared object file')\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), ROOT]))
    r = subprocess.run(CLI + ["--transport", "ros2"], env=env, cwd=ROOT, capture_output=True, text=True,
                       timeout=50)
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "[ros2]" in lines[0] and "pip install" in lines[0], r.stderr


def test_without_cyclonedds_require_raises_an_import_error(monkeypatch):
    from ddr_pursuit.bridge.ros2 import Ros2Unavailable, require
    monkeypatch.setitem(sys.modules, "cyclonedds", None)
    monkeypatch.setitem(sys.modules, "cyclonedds.domain", None)
    with pytest.raises(Ros2Unavailable) as e:
        require()
    assert isinstance(e.value, ImportError) and "[ros2]" in str(e.value)
