"""The run record against readers we did not write: Foxglove Studio's own MCAP loading code (the worker of
the npm package @foxglove/studio-base 1.48.0, the last open-source Foxglove Studio: ``@mcap/core`` and
``parseChannel`` / ``parseJsonSchema``, which Lichtblick still uses) loads every channel of a ``run --record``
file, and the 3D view's messages conform to Foxglove's published schemas (npm @foxglove/schemas).

The packages are installed by this file (npm, pinned in tests/oracles/package.json, cached); without Node.js
or npm the tests skip, except under CI=true where they fail (see tests/oracles/README.md)."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from ddr_pursuit.runtime import record_foxglove
from ddr_pursuit.runtime.record_format import SCHEMAS, TOPICS
from ddr_pursuit.runtime.record_read import read_record

ROOT = Path(__file__).resolve().parents[1]
ORACLES = ROOT / "tests" / "oracles"
PINS = json.loads((ORACLES / "package.json").read_text())["dependencies"]
CACHE = Path(os.environ.get("DDR_ORACLE_CACHE", Path.home() / ".cache" / "ddr-pursuit" / "npm-oracles"))
#: every channel of a record and the schema name a viewer sees on it
CHANNELS = {**{TOPICS[k]: SCHEMAS[k]["title"] for k in TOPICS},
            **{record_foxglove.TOPICS[k]: record_foxglove.SCHEMAS[k]["title"] for k in record_foxglove.TOPICS}}


def _unavailable(why: str):
    """Under CI a missing oracle is a failure, never a silent skip."""
    if os.environ.get("CI") == "true":
        pytest.fail(f"the Foxglove oracle cannot run on CI: {why}")
    pytest.skip(f"the Foxglove oracle cannot run here: {why}")


def _installed(root: Path) -> bool:
    for name, version in PINS.items():
        meta = root / "node_modules" / name / "package.json"
        if not meta.exists() or json.loads(meta.read_text()).get("version") != version:
            return False
    return True


@pytest.fixture(scope="session")
def node_modules():
    """The pinned oracle packages, installed once (npm, no install scripts) into the cache folder."""
    import fcntl
    node, npm = shutil.which("node"), shutil.which("npm")
    if not node or not npm:
        _unavailable("Node.js and npm are needed (Debian: apt-get install nodejs npm)")
    major = subprocess.run([node, "--version"], capture_output=True, text=True).stdout.strip().lstrip("v")
    if int(major.split(".")[0] or 0) < 20:
        _unavailable(f"Node.js >= 20 is needed (fs.openAsBlob), found {major}")
    root = CACHE / "-".join(f"{n.split('/')[-1]}-{v}" for n, v in sorted(PINS.items()))
    root.mkdir(parents=True, exist_ok=True)
    with open(root / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one installer at a time (parallel test runs share the cache)
        if not _installed(root):
            shutil.copy(ORACLES / "package.json", root / "package.json")
            r = subprocess.run([npm, "install", "--ignore-scripts", "--no-package-lock", "--no-audit", "--no-fund",
                                "--loglevel=error"], cwd=root, capture_output=True, text=True, timeout=900)
            if r.returncode != 0 or not _installed(root):
                _unavailable(f"npm install failed ({r.returncode}): {r.stderr.strip()[-400:]}")
    return root / "node_modules"


def foxglove_open(node_modules: Path, path) -> dict:
    """What Foxglove Studio's MCAP worker makes of ``path``: topics, problems, messages per topic."""
    r = subprocess.run(["node", str(ORACLES / "foxglove_open.cjs"), str(node_modules / "@foxglove" / "studio-base"),
                        str(path)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A record from the command line: ``run --record`` of a capture (SIL plant, simulated time)."""
    from ddr_pursuit.runtime.cli import main as cli
    path = tmp_path_factory.mktemp("fox") / "run.mcap"
    assert cli(["run", "--transport", "plant", "--sim-time", "--scenario", "capture-default", "--no-plot",
                "--record", str(path)]) == 0
    return path


def test_foxglove_studio_loads_every_channel_of_a_run_record(node_modules, recorded):
    out = foxglove_open(node_modules, recorded)
    rec = read_record(recorded)
    assert out["studio_base"] == PINS["@foxglove/studio-base"]
    assert out["problems"] == [] and out["decode_problems"] == []
    assert {t["name"]: t["schemaName"] for t in out["topics"]} == CHANNELS and len(CHANNELS) == 8
    assert out["messages"] == rec.channels  # every message of every channel decoded by the viewer
    assert out["first"]["/ddr/tick"] == rec.ticks[0] and out["first"]["/ddr/config"] == rec.config
    for name in ("ddr_pursuit.Tick", "ddr_pursuit.Tick.sent", "foxglove.SceneUpdate.entities.cubes"):
        assert name in out["datatypes"]  # the fields a plot panel offers (e.g. /ddr/tick.sent.left)


def test_foxglove_studio_decodes_the_refusals_by_reason_of_a_can_run(node_modules, run_rig, tmp_path):
    """/ddr/inputs with messages (the plant run above has no input surface): a CAN run given unknown ids, wrong
    lengths and an error frame; the viewer decodes every count as the record has it."""
    from test_record_rejections import _can_record
    path = tmp_path / "can.mcap"
    _can_record(run_rig, path, "fox-can")
    out = foxglove_open(node_modules, path)
    rec = read_record(path)
    assert out["problems"] == [] and out["decode_problems"] == [] and out["messages"] == rec.channels
    assert out["messages"]["/ddr/inputs"] == len(rec.inputs) >= 2
    assert out["first"]["/ddr/inputs"] == rec.inputs[0]
    for name in ("ddr_pursuit.Inputs", "ddr_pursuit.Inputs.rejected", "ddr_pursuit.Inputs.detail"):
        assert name in out["datatypes"]  # a plot panel offers /ddr/inputs.rejected.ignored_unknown
    assert rec.refusals()["can bus"]["rejected"] == {"ignored_unknown": 3, "ignored_malformed": 2, "error_frames": 1}


def _mcap_with(tmp_path, schemas: dict) -> Path:
    from mcap.writer import Writer
    path = tmp_path / "old.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        for k, (topic, schema) in enumerate(schemas.items()):
            sid = w.register_schema(name=f"old.{k}", encoding="jsonschema", data=json.dumps(schema).encode())
            cid = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
            w.add_message(cid, log_time=k, publish_time=k, data=b'{"a": null, "o": {}}')
        w.finish()
    return path


def test_the_viewer_refuses_the_schema_forms_the_record_used_to_have(node_modules, tmp_path):
    """The oracle can fail: the two forms the record's schemas had until now each lose their channel."""
    path = _mcap_with(tmp_path, {
        "/type-list": {"type": "object", "properties": {"a": {"type": ["number", "null"]}}},
        "/no-properties": {"type": "object", "properties": {"o": {"type": "object"}}}})
    out = foxglove_open(node_modules, path)
    assert out["topics"] == [] and len(out["problems"]) == 2
    assert 'Unsupported type ["number","null"] for a' in out["problems"][0]
    assert "/no-properties" in out["problems"][1] and "undefined" in out["problems"][1]


def test_a_crashed_record_opens_in_foxglove_as_far_as_replay_recovers_it(node_modules, recorded, tmp_path):
    data = recorded.read_bytes()
    part = tmp_path / "cut.mcap.part"
    part.write_bytes(data[: len(data) * 2 // 3])  # what a kill mid-run leaves: no summary, no footer
    rec = read_record(part, recover=True)
    out = foxglove_open(node_modules, part)
    assert rec.recovered is not None and len(rec.ticks) > 100
    assert [p for p in out["problems"] if "unindexed" not in p] == [] and out["decode_problems"] == []
    assert out["messages"] == rec.channels


@pytest.fixture(scope="module")
def foxglove_schemas(node_modules):
    """Foxglove's published JSON schemas (npm @foxglove/schemas), by well-known name."""
    js = "console.log(JSON.stringify(require(process.argv[1])))"
    r = subprocess.run(["node", "-e", js, str(node_modules / "@foxglove" / "schemas" / "jsonschema")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return {s["title"]: s for s in json.loads(r.stdout).values() if isinstance(s, dict) and "title" in s}


def _declared_in(ours: dict, theirs: dict, where: str) -> None:
    """Every field our schema declares is in Foxglove's, with the same type (enums: the same constants)."""
    if "oneOf" in ours:
        assert ours["oneOf"] == [{"title": o["title"], "const": o["const"]} for o in theirs["oneOf"]], where
        return
    assert ours["type"] == theirs["type"], where
    if ours["type"] == "object":
        for k, v in ours["properties"].items():
            assert k in theirs["properties"], f"{where}.{k}"
            _declared_in(v, theirs["properties"][k], f"{where}.{k}")
    elif ours["type"] == "array":
        _declared_in(ours["items"], theirs["items"], f"{where}[]")


def test_the_3d_view_conforms_to_foxglove_s_published_schemas(foxglove_schemas, recorded):
    import jsonschema
    from mcap.reader import make_reader
    for schema in record_foxglove.SCHEMAS.values():
        _declared_in(schema, foxglove_schemas[schema["title"]], schema["title"])
    validators = {record_foxglove.TOPICS[k]: jsonschema.Draft7Validator(foxglove_schemas[s["title"]])
                  for k, s in record_foxglove.SCHEMAS.items()}
    seen = {t: 0 for t in validators}
    ids = set()
    with open(recorded, "rb") as f:
        for _schema, channel, msg in make_reader(f).iter_messages(topics=list(validators)):
            m = json.loads(msg.data)
            validators[channel.topic].validate(m)  # every required member there, every type right
            seen[channel.topic] += 1
            ids |= {e["id"] for e in m.get("entities", ())}
    assert min(seen.values()) >= 60  # 10 Hz over the 6.5 s chase, and the last tick
    assert ids == {"robot", "evader", "capture_circle"}
