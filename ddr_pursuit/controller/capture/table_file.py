"""The capture table's file: a zip of ``.npy`` members, read with every size checked before inflating.

Layout (``np.savez_compressed``-compatible): ``meta.npy`` (one JSON string:
``format``, ``params`` the :meth:`CaptureParams.key`, ``build`` the resolved
build options, ``sha256`` of the content), ``cells.npy`` (uint8, n x n, 0/1)
and optionally ``values.npy`` (float64, m x m).

The hash covers the canonical JSON of the meta without ``sha256`` and, per
member in name order, its name, dtype, shape and bytes: any altered option or
cell is refused, not silently used (it is a checksum against corruption and
edits, not a signature against someone who can rewrite the file).

Reading never calls ``np.load``: the path must be a regular file (a FIFO is
refused without blocking), the zip directory's *declared* member sizes are
checked against fixed limits before anything is read (zipfile never inflates
a member past its declared size), each ``.npy`` header is checked (dtype,
shape, byte count) before its data is read, and every failure, whatever the
library raised, becomes one :class:`TableError`.
"""
from __future__ import annotations

import hashlib
import io
import json
import math
import os
import stat
import zipfile

import numpy as np
from numpy.lib import format as npy

from ..errors import TableError, TableMismatchError

__all__ = ["FORMAT", "BUILD_KEYS", "CELLS_MAX_SIDE", "VALUES_MAX_SIDE", "MEMBER_LIMITS", "content_hash",
           "write_table", "read_table"]

FORMAT = "ddr-pursuit capture table v2"
BUILD_KEYS = ("half_width", "resolution", "us_band", "value_resolution", "value_half_width")
#: largest cell grid side [-] and value grid side [-]
CELLS_MAX_SIDE = 4096
VALUES_MAX_SIDE = 1024
_HEADER = 4096  # room for an .npy header [byte]
#: member -> (allowed dtype kinds, largest declared uncompressed size [byte])
MEMBER_LIMITS = {
    "meta.npy": ("U", 256 * 1024),
    "cells.npy": ("u", CELLS_MAX_SIDE ** 2 + _HEADER),
    "values.npy": ("f", 8 * VALUES_MAX_SIDE ** 2 + _HEADER),
}
_FILE_MAX = sum(v[1] for v in MEMBER_LIMITS.values()) + 64 * 1024  # plus zip overhead [byte]


def content_hash(meta: dict, arrays: dict) -> str:
    """SHA-256 (hex) of ``meta`` without its ``sha256`` key and of every array, in name order."""
    h = hashlib.sha256()
    h.update(json.dumps({k: v for k, v in meta.items() if k != "sha256"}, sort_keys=True).encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"\0{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def write_table(path, params_key: dict, build: dict, arrays: dict) -> None:
    """Write ``arrays`` with their meta (format, ``params_key``, ``build``, hash) to ``path``."""
    meta = {"format": FORMAT, "params": params_key, "build": {k: float(build[k]) for k in BUILD_KEYS}}
    meta["sha256"] = content_hash(meta, arrays)
    with open(path, "wb") as f:
        np.savez_compressed(f, meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)


def read_table(path, params_key: dict) -> tuple[dict, dict]:
    """``(meta, arrays)`` of the intact table at ``path`` built for ``params_key``.

    TableMismatchError for another parameter set; TableError for anything else wrong.
    """
    try:
        raw = _read_members(path)
        meta = _parse_meta(raw.pop("meta"))
    except TableError:
        raise
    except Exception as e:  # BadZipFile, zlib.error, EOFError, ...: whatever the bytes make a library raise
        raise TableError(f"{path}: not a readable capture table ({type(e).__name__}: {e})") from None
    if meta.get("format") != FORMAT:
        raise TableError(f"{path}: format {meta.get('format')!r}, expected {FORMAT!r} (rebuild the table)")
    if meta.get("sha256") != content_hash(meta, raw):
        raise TableError(f"{path}: content does not match its sha256 (altered or corrupt)")
    if meta.get("params") != params_key:
        raise TableMismatchError(f"{path}: built for {meta.get('params')}, not for {params_key}")
    _check_build(path, meta.get("build"))
    _check_arrays(path, raw, meta["build"])
    return meta, raw


def _open_regular(path) -> io.BufferedReader:
    """``path`` opened for reading if it is a regular file of sane size (a FIFO never blocks us)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        raise TableError(f"{path}: {e.strerror}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise TableError(f"{path}: not a regular file")
    if st.st_size > _FILE_MAX:
        os.close(fd)
        raise TableError(f"{path}: {st.st_size} bytes, more than a capture table can be ({_FILE_MAX})")
    return os.fdopen(fd, "rb")


def _read_members(path) -> dict:
    """Every member as an array, each declared size checked before it is read."""
    out = {}
    with _open_regular(path) as f, zipfile.ZipFile(f) as z:
        infos = z.infolist()
        names = [i.filename for i in infos]
        if len(set(names)) != len(names) or not set(names) <= set(MEMBER_LIMITS) or "meta.npy" not in names \
                or "cells.npy" not in names:
            raise TableError(f"{path}: members {sorted(names)}, expected meta.npy, cells.npy [, values.npy]")
        for i in infos:
            kinds, limit = MEMBER_LIMITS[i.filename]
            if i.file_size > limit:
                raise TableError(f"{path}: {i.filename} inflates to {i.file_size} bytes (limit {limit}): refused "
                                 "before decompression")
            if i.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
                raise TableError(f"{path}: {i.filename}: compression method {i.compress_type} not accepted")
            with z.open(i) as m:
                out[i.filename[:-4]] = _read_npy(path, i.filename, m, kinds, i.file_size)
    return out


def _read_npy(path, name: str, f, kinds: str, size: int) -> np.ndarray:
    """One ``.npy`` from the stream ``f`` of declared ``size`` [byte]: header checked, then data."""
    version = npy.read_magic(f)
    header = npy.read_array_header_1_0 if version == (1, 0) else npy.read_array_header_2_0
    shape, fortran, dtype = header(f)
    if dtype.hasobject or dtype.kind not in kinds or len(shape) > 2:
        raise TableError(f"{path}: {name} holds {dtype} of shape {shape}: not a table member")
    nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
    if nbytes > size:
        raise TableError(f"{path}: {name} header promises {nbytes} bytes in a {size}-byte member")
    data = f.read(nbytes)
    if len(data) != nbytes:
        raise TableError(f"{path}: {name} truncated ({len(data)} of {nbytes} bytes)")
    return np.frombuffer(data, dtype=dtype).reshape(shape, order="F" if fortran else "C").copy()


def _parse_meta(a: np.ndarray) -> dict:
    meta = json.loads(str(a[()]) if a.ndim == 0 else "")
    if not isinstance(meta, dict):
        raise TableError("meta is not a JSON object")
    return meta


def _check_build(path, b) -> None:
    """The build options: present, finite, in the ranges :meth:`CapturePolicyTable.build` allows."""
    if not isinstance(b, dict) or set(b) != set(BUILD_KEYS) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in b.values()):
        raise TableError(f"{path}: build options {b!r}: need finite {', '.join(BUILD_KEYS)}")
    hw, h = b["half_width"], b["resolution"]
    if not (0.0 < h <= hw and hw / h <= CELLS_MAX_SIDE + 0.5):
        raise TableError(f"{path}: half_width={hw!r}, resolution={h!r}: need finite 0 < resolution <= half_width "
                         f"[m] and at most {CELLS_MAX_SIDE} cells per side")
    if not 0.0 <= b["us_band"] < 0.5:
        raise TableError(f"{path}: us_band={b['us_band']!r}: must be in [0, 0.5) rad")
    if b["value_resolution"] < 0.0 or b["value_half_width"] < 0.0:
        raise TableError(f"{path}: value_resolution={b['value_resolution']!r}, value_half_width="
                         f"{b['value_half_width']!r}: must be >= 0 [m]")


def _check_arrays(path, arrays: dict, b: dict) -> None:
    """Cells: uint8 0/1, n x n for the build's grid; values (if any): float64, square, >= 0 or NaN/inf."""
    cells = arrays["cells"]
    n = int(round(b["half_width"] / b["resolution"]))
    if cells.dtype != np.uint8 or cells.shape != (n, n) or cells.max(initial=0) > 1:
        raise TableError(f"{path}: cells {cells.dtype} {cells.shape}: need uint8 0/1 of shape {(n, n)}")
    v = arrays.get("values")
    if (v is None) != (b["value_resolution"] == 0.0):
        raise TableError(f"{path}: value grid {'missing' if v is None else 'present'} but value_resolution="
                         f"{b['value_resolution']!r}")
    if v is not None and (v.dtype != np.float64 or v.ndim != 2 or v.shape[0] != v.shape[1] or v.shape[0] < 2
                          or np.any(v < 0.0)):
        raise TableError(f"{path}: values {v.dtype} {v.shape}: need float64 (m, m), m >= 2, no negative time")
