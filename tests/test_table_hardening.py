"""Issue 15, items 9 and 10: corrupt, altered and oversized tables are one TableError; the build fits
memory for any valid parameters or names the parameter that makes it impossible."""
import io
import json
import os
import threading
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ddr_pursuit.controller.capture import CaptureGame, CapturePolicyTable
from ddr_pursuit.controller.capture.table import N_DEFAULT, region1_radius
from ddr_pursuit.controller.capture.table_file import FORMAT, MEMBER_LIMITS, content_hash
from ddr_pursuit.controller.errors import ParameterError, TableError, TableMismatchError
from ddr_pursuit.controller.loop import PursuitController
from ddr_pursuit.controller.params import CaptureParams

P = CaptureParams(1.0, 0.5, 0.3, 0.5)
G = CaptureGame(P)
T = CapturePolicyTable.build(G, resolution=0.02)
TALLY = {"tables": 0, "clean": 0}


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    path = tmp_path_factory.mktemp("t") / "good.npz"
    T.save(path)
    return path.read_bytes()


def _members(data: bytes) -> dict:
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        return {n: z.read(n) for n in z.namelist()}


def _zip(members: dict, method=zipfile.ZIP_DEFLATED) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", method) as z:
        for n, d in members.items():
            z.writestr(n, d)
    return buf.getvalue()


def _npy(a) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.asarray(a), allow_pickle=True)
    return buf.getvalue()


def _meta(data: bytes) -> dict:
    return json.loads(str(np.load(io.BytesIO(_members(data)["meta.npy"]))[()]))


def _with_meta(data: bytes, meta: dict, rehash=False, arrays=None) -> bytes:
    m = _members(data)
    if rehash:
        arrays = arrays or {k: np.load(io.BytesIO(m[k + ".npy"])) for k in ("cells", "values")}
        meta = dict(meta, sha256=content_hash(meta, arrays))
    m["meta.npy"] = _npy(np.array(json.dumps(meta)))
    return _zip(m)


def _load(tmp_path, data: bytes, name="t.npz", **kw):
    path = tmp_path / name
    path.write_bytes(data)
    return CapturePolicyTable.load(path, P, **kw)


def _refused(tmp_path, data, match=None, exc=TableError):
    TALLY["tables"] += 1
    with pytest.raises(exc, match=match):
        _load(tmp_path, data)
    TALLY["clean"] += 1


def test_round_trip_keeps_the_build_options_and_the_controls(tmp_path, good):
    t = _load(tmp_path, good)
    assert t.build_options == T.build_options
    assert t._cells == T._cells and t.values.tobytes() == T.values.tobytes()
    assert _meta(good)["format"] == FORMAT and len(_meta(good)["sha256"]) == 64


# -- altered -------------------------------------------------------------------------------------------
def test_an_altered_option_with_matching_parameters_is_refused(tmp_path, good):
    meta = _meta(good)
    meta["build"]["us_band"] = 1.5            # the finding: changed 93 % of the controls, silently
    _refused(tmp_path, _with_meta(good, meta), "sha256")
    meta["build"]["us_band"] = 0.3            # in range, still not what was built
    _refused(tmp_path, _with_meta(good, meta), "sha256")


def test_an_altered_cell_is_refused(tmp_path, good):
    m = _members(good)
    cells = np.load(io.BytesIO(m["cells.npy"])).copy()
    cells[3, 4] ^= 1
    m["cells.npy"] = _npy(cells)
    _refused(tmp_path, _zip(m), "sha256")


def test_a_rehashed_table_with_an_out_of_range_option_is_still_refused(tmp_path, good):
    meta = _meta(good)
    meta["build"]["us_band"] = 1.5
    _refused(tmp_path, _with_meta(good, meta, rehash=True), "us_band")


def test_other_build_options_than_requested_are_a_mismatch(tmp_path, good):
    with pytest.raises(TableMismatchError, match="us_band"):
        _load(tmp_path, good, us_band=0.05)
    t = _load(tmp_path, good, us_band=T.us_band, resolution=None)
    with pytest.raises(TableMismatchError, match="us_band"):
        PursuitController(mode="capture", capture=P, capture_table=t, table_kwargs={"us_band": 0.05}).configure()


def test_a_v1_table_is_refused_with_a_rebuild_hint(tmp_path, good):
    meta = {"format": "ddr-pursuit capture table v1", "params": P.key(), "half_width": T.half_width,
            "resolution": T.resolution}
    _refused(tmp_path, _with_meta(good, meta), "rebuild")


# -- corrupt -------------------------------------------------------------------------------------------
def _corrupt_variants(good: bytes):
    m = _members(good)
    cells = np.load(io.BytesIO(m["cells.npy"]))
    meta = _meta(good)
    v = {
        "empty": b"", "not a zip": b"hello world" * 10, "zip magic only": b"PK\x03\x04" + bytes(40),
        "pickle bomb in a member": _zip(dict(m, **{"cells.npy": _npy(np.array([object()], dtype=object))})),
        "meta not json": _zip(dict(m, **{"meta.npy": _npy(np.array("{nope"))})),
        "meta a list": _zip(dict(m, **{"meta.npy": _npy(np.array("[1, 2]"))})),
        "meta an int array": _zip(dict(m, **{"meta.npy": _npy(np.arange(3))})),
        "no meta": _zip({"cells.npy": m["cells.npy"]}),
        "no cells": _zip({"meta.npy": m["meta.npy"]}),
        "extra member": _zip(dict(m, **{"evil.npy": m["cells.npy"]})),
        "cells are floats": _zip(dict(m, **{"cells.npy": _npy(cells.astype(float))})),
        "cells 3-d": _zip(dict(m, **{"cells.npy": _npy(cells[None])})),
        "npy bad magic": _zip(dict(m, **{"cells.npy": b"\x93NUMPX" + m["cells.npy"][6:]})),
        "npy header garbage": _zip(dict(m, **{"cells.npy": m["cells.npy"][:10] + b"{'descr': zz"
                                               + m["cells.npy"][22:]})),
        "npy truncated": _zip(dict(m, **{"cells.npy": m["cells.npy"][:200]})),
        "npy header lies (10^12 cells)": _zip(dict(m, **{"cells.npy": _npy(np.zeros(2, np.uint8)).replace(
            b"(2,)", b"(1000000000000,)")})),
        "bzip2 member": _zip(m, zipfile.ZIP_BZIP2),
        "no build options": _with_meta(good, {k: v for k, v in meta.items() if k != "build"}),
        "NaN option": _with_meta(good, dict(meta, build=dict(meta["build"], resolution=float("nan"))), rehash=True),
        "string option": _with_meta(good, dict(meta, build=dict(meta["build"], half_width="2")), rehash=True),
    }
    for cut in (10, len(good) // 3, len(good) // 2, len(good) - 30, len(good) - 1):
        v[f"truncated at {cut}"] = good[:cut]
    flipped = bytearray(good)
    flipped[len(good) // 2] ^= 0xFF
    v["one byte flipped in the middle"] = bytes(flipped)
    return v


def test_every_corrupt_variant_is_one_table_error(tmp_path, good):
    variants = _corrupt_variants(good)
    assert len(variants) >= 22
    for name, data in variants.items():
        TALLY["tables"] += 1
        try:
            _load(tmp_path, data)
        except TableError:
            TALLY["clean"] += 1
            continue
        except Exception as e:  # noqa: BLE001  (the point of the test)
            pytest.fail(f"{name}: {type(e).__name__}: {e}")
        pytest.fail(f"{name}: accepted")


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.integers(0, 10 ** 9), st.integers(1, 255)), min_size=1, max_size=6))
def test_random_byte_damage_is_a_table_error_or_an_identical_table(tmp_path, good, flips):
    data = bytearray(good)
    for at, x in flips:
        data[at % len(data)] ^= x
    TALLY["tables"] += 1
    try:
        t = _load(tmp_path, bytes(data))
    except TableError:
        TALLY["clean"] += 1
        return
    # damage only in zip padding / unused fields: what loaded is the intact table
    assert t._cells == T._cells and t.build_options == T.build_options
    TALLY["clean"] += 1


# -- oversized -----------------------------------------------------------------------------------------
def _bomb(member="cells.npy", size=100 * 1024 * 1024) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        zi = zipfile.ZipInfo(member)
        zi.compress_type = zipfile.ZIP_DEFLATED
        with z.open(zi, "w", force_zip64=True) as w:
            chunk = bytes(1 << 20)
            for _ in range(size >> 20):
                w.write(chunk)
        z.writestr("meta.npy", _npy(np.array("{}")))
    return buf.getvalue()


def test_a_decompression_bomb_is_refused_before_it_is_inflated(tmp_path, monkeypatch):
    data = _bomb()
    assert len(data) < 1024 * 1024                       # 100 MiB of zeros in ~100 KiB
    opened = []
    real_open = zipfile.ZipFile.open
    monkeypatch.setattr(zipfile.ZipFile, "open", lambda self, name, *a, **k: (opened.append(name), real_open(
        self, name, *a, **k))[1])
    _refused(tmp_path, data, "before decompression")
    assert not any(getattr(n, "filename", n) == "cells.npy" for n in opened)


def test_member_limits_cover_the_largest_table_build_allows():
    assert MEMBER_LIMITS["cells.npy"][1] >= 4096 ** 2 + 128 and MEMBER_LIMITS["values.npy"][1] >= 8 * 1024 ** 2


def test_a_fifo_and_a_directory_are_refused_without_blocking(tmp_path):
    fifo = tmp_path / "fifo.npz"
    os.mkfifo(fifo)
    out = []
    th = threading.Thread(target=lambda: out.append(pytest.raises(TableError, CapturePolicyTable.load, fifo, P)),
                          daemon=True)
    th.start()
    th.join(5.0)
    assert not th.is_alive() and out
    with pytest.raises(TableError):
        CapturePolicyTable.load(tmp_path, P)
    with pytest.raises(TableError):
        CapturePolicyTable.load(tmp_path / "missing.npz", P)


# -- build resolution ----------------------------------------------------------------------------------
def test_a_slow_evader_and_a_large_capture_distance_configure():
    p = CaptureParams(1.0, 0.01, 1.0, 5.0)            # the finding: wanted 22 001^2 cells
    t = CapturePolicyTable.build(CaptureGame(p))
    assert t.n <= N_DEFAULT and t.half_width >= region1_radius(p) and t.resolution <= p.l / 8
    c = PursuitController(mode="capture", capture=p).configure()
    assert c is not None


def test_the_default_resolution_is_unchanged_where_it_fits():
    assert CapturePolicyTable.build(G, value_resolution=0.0).resolution == pytest.approx(P.l / 200)


def test_an_impossible_table_names_the_parameter():
    p = CaptureParams(1.0, 1e-5, 1.0, 1.0)
    with pytest.raises(ParameterError, match="ve_max/vp_max"):
        CapturePolicyTable.build(CaptureGame(p), value_resolution=0.0)


def test_a_too_fine_explicit_resolution_says_the_smallest_one_that_works():
    with pytest.raises(ParameterError, match="resolution >= "):
        CapturePolicyTable.build(G, resolution=1e-6)
