"""Precomputed feedback policy: the partition of the first quadrant as a lookup table.

Configure time (numpy): the region-I indicator of the first quadrant on a square grid of
cell size ``h`` [m] covering ``[0, half_width]^2``, sampled at cell centres (vectorised
region-I test, :func:`~controller.capture.rotation.region1_mask`). In the first quadrant the
control is FORWARD in region I and CW everywhere else (regions II, III and the escape
region), so this one bit per cell is the whole policy; the other quadrants follow by
symmetry. Cells within ``EDGE_CELLS`` cells of a change of that bit (the region's boundary)
are flagged at construction, and there the hot path runs the closed-form region-I test
(:func:`~controller.capture.quadrant1.in_region1`; 2 % of the cells at (1, 0.7, 1, 1); a
call there cost 6.7 us against 2.1 us with the centre's bit, on random states 1.4 us either
way, on the loaded 2-core machine) instead of trusting the cell's centre: next to the
transition surface the optimal path runs along the boundary, within a cell of it, and a
centre-sampled cell said "rotate" in region I (at (1, 0.7, 1, 1) from (0.3, 1.15), 100 Hz:
+1.9 % of the value through the loop, +0.4 % with the exact test; docs/theory-check.md
section 12). Region I is bounded (``r <= R_I``, the largest radius of the TS, the barrier
and ``y_c``), so beyond the table the rule "rotate towards the evader" is exact; ``build``
refuses a ``half_width`` that does not cover region I.

Hot path (:meth:`CapturePolicyTable.control`): scalar float math and one ``bytes``
index; no numpy, no allocation that survives the call. Non-finite input -> ``STOP``.

Value grid (:meth:`CapturePolicyTable.time_to_capture`): ``CaptureGame.value`` [s] at
the nodes of a coarser square grid (spacing ``value_resolution`` [m], default
``(l + b) / 8``) over ``[0, value_half_width]^2`` (default ``6 (l + b)``), first quadrant
only (the value is even in ``x`` and in ``y``: mirror and forward/backward symmetry,
checked numerically), looked up bilinearly from a tuple of floats. Where the evader
escapes (value ``inf``) a node holds NaN, and any cell touching such a node returns
NaN ("unknown", never a large number that looks like a time); beyond the grid: NaN.

Saved tables (:mod:`.table_file`) carry the build options and a SHA-256 of their
content; :meth:`CapturePolicyTable.load` refuses, with one :class:`TableError`, any
file that is not such a table, is corrupt, altered or too large (checked from the
zip directory before anything is inflated).
"""
from __future__ import annotations

import math
import random

import numpy as np

from ..errors import ParameterError, TableError, TableMismatchError
from ..params import CaptureParams
from ..wheels import BACKWARD, CCW, CW, FORWARD, STOP
from .primary import barrier_end, barrier_splits, ts_point
from .quadrant1 import in_region1
from .rotation import region1_mask
from .table_file import CELLS_MAX_SIDE, VALUES_MAX_SIDE, read_table, write_table

__all__ = ["CapturePolicyTable", "region1_radius", "value_grid", "region1_cells", "pick_resolution",
           "N_DEFAULT", "N_MAX", "H_MAX_PER_L", "EDGE_CELLS", "edge_flags"]

_NAN = math.nan
#: default cells per side at most [-] (above it the default cell grows; ~0.4 s, ~20 MB to build)
N_DEFAULT = 1024
#: cells per side at most [-] (16 MiB of cells)
N_MAX = CELLS_MAX_SIDE
#: a cell larger than l / this cannot resolve the partition near the capture circle [-]
H_MAX_PER_L = 8.0
#: cells next to a boundary of region I (this many cells either side) use the exact test [-]
EDGE_CELLS = 2
#: rows of the region-I mask evaluated at once (bounds the build's temporaries to a few MB)
_MASK_ROWS = 64


def pick_resolution(p: CaptureParams, half_width: float, resolution: float | None) -> float:
    """Cell size [m] of a table over ``[0, half_width]^2`` [m]: ``resolution`` if given and
    feasible, else ``l / 200`` coarsened to at most ``N_DEFAULT`` cells per side (never
    coarser than ``l / 8``). ParameterError names the parameter that makes it impossible."""
    if resolution is not None:
        h = float(resolution)
        if not (math.isfinite(h) and 0.0 < h <= half_width):
            raise ParameterError(f"resolution={resolution!r}: must be finite, > 0 and <= half_width")
        if math.ceil(half_width / h) > N_MAX:
            raise ParameterError(f"resolution={h!r}: {math.ceil(half_width / h)} cells per side is too many "
                                 f"(max {N_MAX}); use resolution >= {half_width / N_MAX:.6g} m")
        return h
    h = max(p.l / 200.0, half_width / N_DEFAULT)
    if h > p.l / H_MAX_PER_L:
        h = p.l / H_MAX_PER_L
        need = math.ceil(half_width / h)
        if need > N_MAX:
            # region I reaches about l vp/ve (y_c = l / rho_v): the speed ratio is what decides
            rho = p.ve_max / p.vp_max
            raise ParameterError(
                f"ve_max/vp_max={rho:.6g}: region I reaches {half_width / 1.1:.6g} m, "
                f"{half_width / 1.1 / p.l:.6g} capture distances l; a table of at most {N_MAX} cells of "
                f"<= l/{H_MAX_PER_L:g} per side cannot cover it (needs ve_max/vp_max >= about "
                f"{rho * need / N_MAX:.3g})")
    return h


def region1_cells(p: CaptureParams, n: int, h: float) -> np.ndarray:
    """Region-I indicator [j, i] (uint8) at the cell centres ``((i + 1/2) h, (j + 1/2) h)`` [m],
    evaluated ``_MASK_ROWS`` rows at a time so the build's memory stays bounded for any ``n``."""
    c = (np.arange(n) + 0.5) * h
    out = np.empty((n, n), dtype=np.uint8)
    for j0 in range(0, n, _MASK_ROWS):
        X, Y = np.meshgrid(c, c[j0:j0 + _MASK_ROWS])
        out[j0:j0 + _MASK_ROWS] = region1_mask(p, X, Y)[0]
    return out


def edge_flags(cells: np.ndarray, reach: int = EDGE_CELLS) -> np.ndarray:
    """Cells [j, i] (bool) within ``reach`` cells (8-neighbourhood) of a cell whose region-I bit
    differs: where a cell's centre does not decide for the whole cell. The table's outer
    border is not a boundary (edge padding)."""
    c = np.asarray(cells, dtype=bool)
    n0, n1 = c.shape
    pad = np.pad(c, 1, mode="edge")
    diff = np.zeros_like(c)
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            diff |= pad[1 + dj:1 + dj + n0, 1 + di:1 + di + n1] != c
    for _ in range(max(0, reach - 1)):  # grow the band: the first ring is the disagreement itself
        pad = np.pad(diff, 1, mode="constant")
        grown = diff.copy()
        for dj in (-1, 0, 1):
            for di in (-1, 0, 1):
                grown |= pad[1 + dj:1 + dj + n0, 1 + di:1 + di + n1]
        diff = grown
    return diff


def region1_radius(p: CaptureParams) -> float:
    """Largest distance [m] from the origin of a region-I state (first quadrant)."""
    r = max(p.y_c, math.hypot(*barrier_end(p)))
    if not barrier_splits(p):
        for k in range(201):
            s = p.s_c + (p.S - p.s_c) * k / 200
            r = max(r, math.hypot(*ts_point(p, s)))
    return r


def value_grid(game, spacing: float, n: int, progress=None) -> np.ndarray:
    """``game.value`` [s] at the nodes ``(i h, j h)``, ``h = spacing`` [m], ``i, j < n``; ``[j, i]``
    indexing (row = y); ``inf`` where the evader escapes, NaN where the solver gives up.
    ``progress(rows_done, n)`` is called after each row (None: not at all)."""
    out = np.empty((n, n))
    for j in range(n):
        for i in range(n):
            try:
                out[j, i] = game.value(i * spacing, j * spacing)
            except ValueError:  # StateError: no characteristic found (reported as unknown)
                out[j, i] = math.nan
        if progress is not None:
            progress(j + 1, n)
    return out


class CapturePolicyTable:
    """Bang-bang feedback ``(x, y) [m] -> control code`` from a precomputed partition."""

    __slots__ = ("params", "half_width", "resolution", "n", "us_band", "_cells", "_inv_h", "_l2", "_rng",
                 "_np_cells", "_tan_band", "values", "value_resolution", "value_half_width", "_vals", "_nv",
                 "_inv_hv", "_seed")

    def __init__(self, params: CaptureParams, half_width: float, resolution: float, cells: np.ndarray,
                 seed: int = 0, us_band: float = 0.01, values: np.ndarray | None = None,
                 value_resolution: float = 0.0) -> None:
        cells = np.ascontiguousarray(cells, dtype=np.uint8)
        n = int(round(half_width / resolution))
        if cells.shape != (n, n):
            raise TableError(f"table cells have shape {cells.shape}, expected {(n, n)}")
        self.params = params
        self.half_width = float(half_width)
        self.resolution = float(resolution)
        self.n = n
        self._np_cells = cells
        # row j (y), column i (x); pre-converted for the hot path: bit 0 = region I at the cell's
        # centre, bit 1 = next to the boundary (the exact test decides there)
        self._cells = (cells | (edge_flags(cells).astype(np.uint8) << 1)).tobytes()
        self._inv_h = 1.0 / self.resolution
        self._l2 = params.l * params.l
        self._rng = random.Random(seed)
        self.us_band = float(us_band)
        self._tan_band = math.tan(self.us_band)  # same US wedge as CaptureGame
        self._seed = seed
        self._set_values(values, value_resolution)

    def _set_values(self, values, value_resolution: float) -> None:
        if values is None:
            self.values = None
            self.value_resolution = 0.0
            self.value_half_width = 0.0
            self._vals: tuple[float, ...] = ()
            self._nv = 0
            self._inv_hv = 0.0
            return
        v = np.array(values, dtype=float)
        hv = float(value_resolution)
        if v.ndim != 2 or v.shape[0] != v.shape[1] or v.shape[0] < 2 or not (math.isfinite(hv) and hv > 0.0):
            raise TableError(f"value grid of shape {v.shape} with spacing {value_resolution!r}: "
                             "expected (n, n), n >= 2, spacing > 0 [m]")
        v[~np.isfinite(v)] = np.nan  # escape (inf) -> NaN: "unknown" on the hot path
        v.setflags(write=False)
        self.values = v
        self.value_resolution = hv
        self._nv = v.shape[0]
        self.value_half_width = hv * (self._nv - 1)
        self._inv_hv = 1.0 / hv
        self._vals = tuple(float(a) for a in v.ravel())  # Python floats: indexing allocates nothing

    # -- configure time ----------------------------------------------------------------
    @classmethod
    def build(cls, game, half_width: float | None = None, resolution: float | None = None, seed: int = 0,
              us_band: float | None = None, value_resolution: float | None = None,
              value_half_width: float | None = None, progress=None) -> CapturePolicyTable:
        """Tabulate ``game`` (a :class:`CaptureGame`) on ``[0, half_width]^2`` [m] with cells of ``resolution`` [m].

        Defaults: ``half_width = 1.1 R_I`` (see :func:`region1_radius`), ``resolution`` by
        :func:`pick_resolution` (``l/200``, coarser when region I is large so the table fits
        ``N_DEFAULT`` cells per side), ``us_band`` [rad] = the game's (the US sliding wedge; set
        ``>= Vp dt / b`` for a loop of period ``dt`` [s]). The value grid: node spacing
        ``value_resolution`` [m] (default ``(l + b) / 8``; ``0`` builds none) up to
        ``value_half_width`` [m] (default ``6 (l + b)``). ``progress(done, total)`` [-] is called
        as the build goes (the value grid's rows, then the cells; None: not at all),
        e.g. a bar of ``ddr_pursuit.runtime.progress`` handed in by the command that builds.
        """
        p = game.params
        r1 = region1_radius(p)
        hw = 1.1 * r1 if half_width is None else float(half_width)
        if not (math.isfinite(hw) and hw >= r1):
            raise ParameterError(f"half_width={half_width!r}: must be >= {r1:.6g} m so the table covers region I")
        h = pick_resolution(p, hw, resolution)
        n = int(math.ceil(hw / h))
        hw = n * h
        band = game.us_band if us_band is None else float(us_band)
        if not (math.isfinite(band) and 0.0 <= band < 0.5):
            raise ParameterError(f"us_band={us_band!r}: must be in [0, 0.5) rad")
        hv = (p.l + p.b) / 8.0 if value_resolution is None else float(value_resolution)
        values, units = None, 1
        if hv != 0.0:
            vhw = 6.0 * (p.l + p.b) if value_half_width is None else float(value_half_width)
            if not (math.isfinite(hv) and hv > 0.0 and math.isfinite(vhw) and vhw >= hv):
                raise ParameterError(f"value_resolution={value_resolution!r}, value_half_width={value_half_width!r}: "
                                     "must be finite, > 0 (or resolution 0: no value grid) and half_width >= resolution [m]")
            nv = int(math.ceil(vhw / hv)) + 1
            if nv > VALUES_MAX_SIDE:
                raise ParameterError(f"value_resolution={hv!r}: {nv}x{nv} nodes is too many "
                                     f"(max {VALUES_MAX_SIDE} per side)")
            # the value grid is ~95 % of the build: its rows are the units, the cells the last one
            units = nv + 1
            values = value_grid(game, hv, nv, None if progress is None else (lambda k, m: progress(k, units)))
        cells = region1_cells(p, n, h)
        if progress is not None:
            progress(units, units)
        return cls(p, hw, h, cells, seed, band, values, hv)

    def reseed(self, seed: int) -> CapturePolicyTable:
        """A copy sharing this table's cells and value grid, with its own dispersal-surface coin
        seeded by ``seed`` (one per run keeps runs independent and repeatable; no rebuild)."""
        t = CapturePolicyTable.__new__(CapturePolicyTable)
        for k in self.__slots__:
            setattr(t, k, getattr(self, k))
        t._rng = random.Random(seed)
        t._seed = seed
        return t

    @property
    def build_options(self) -> dict:
        """The resolved options this table was built with (what :meth:`load` compares)."""
        return {"half_width": self.half_width, "resolution": self.resolution, "us_band": self.us_band,
                "value_resolution": self.value_resolution, "value_half_width": self.value_half_width}

    def check_options(self, **expected) -> None:
        """TableMismatchError unless every given build option [m, rad] equals this table's
        (``None`` values and unknown keys are skipped: "whatever the default was")."""
        have = self.build_options
        for k, v in expected.items():
            if k in have and v is not None and float(v) != have[k]:
                raise TableMismatchError(f"table built with {k}={have[k]!r}, not {k}={v!r}")

    def save(self, path) -> None:
        """Write the table to ``path`` (``.npz``): parameters, build options and content hash."""
        arrays = {"cells": self._np_cells}
        if self.values is not None:
            arrays["values"] = self.values
        write_table(path, self.params.key(), self.build_options, arrays)

    @classmethod
    def load(cls, path, params: CaptureParams, seed: int = 0, **expected) -> CapturePolicyTable:
        """Read a table saved by :meth:`save`. ``TableMismatchError`` unless it was built for
        ``params`` (and with the build options in ``expected``, see :meth:`check_options`);
        ``TableError`` for anything that is not an intact table of sane size."""
        meta, arrays = read_table(path, params.key())
        b = meta["build"]
        try:
            t = cls(params, b["half_width"], b["resolution"], arrays["cells"], seed, b["us_band"],
                    arrays.get("values"), b["value_resolution"])
        except (ParameterError, ValueError, TypeError, ZeroDivisionError, OverflowError) as e:
            raise TableError(f"{path}: inconsistent table ({e})") from None
        if t.values is not None and abs(t.value_half_width - b["value_half_width"]) > 1e-9 * (1 + t.value_half_width):
            raise TableError(f"{path}: value grid spans {t.value_half_width!r} m, its options say "
                             f"{b['value_half_width']!r}")
        t.check_options(**expected)
        return t

    # -- hot path ------------------------------------------------------------------------
    def time_to_capture(self, x: float, y: float) -> float:
        """Bilinear value of the game at ``(x, y)`` [m]: time to capture [s] under optimal play;
        0.0 inside the capture circle; NaN where unknown (no grid, escape, beyond the grid, NaN input)."""
        ax = x if x >= 0.0 else -x
        ay = y if y >= 0.0 else -y
        if ax * ax + ay * ay <= self._l2:
            return 0.0
        inv = self._inv_hv
        u = ax * inv
        w = ay * inv
        if not (u < self._nv - 1 and w < self._nv - 1):  # also: no grid (nv = 0), NaN, inf
            return _NAN
        i = int(u)
        j = int(w)
        u -= i
        w -= j
        n = self._nv
        v = self._vals
        k = j * n + i
        return ((1.0 - w) * ((1.0 - u) * v[k] + u * v[k + 1])
                + w * ((1.0 - u) * v[k + n] + u * v[k + n + 1]))

    def control(self, x: float, y: float) -> int:
        """Control code at the state ``(x, y)`` [m]; ``STOP`` if non-finite or captured."""
        if x - x != 0.0 or y - y != 0.0:  # NaN or +-inf
            return STOP
        ax = x if x >= 0.0 else -x
        ay = y if y >= 0.0 else -y
        if ax * ax + ay * ay <= self._l2:
            return STOP
        if ay == 0.0:  # dispersal surface: instantaneous mixed strategy
            return CW if self._rng.getrandbits(1) else CCW
        if ax <= ay * self._tan_band:  # on the US (or its sliding band) / the y-axis
            return FORWARD if y > 0.0 else BACKWARD
        hw = self.half_width
        if ax < hw and ay < hw:  # compare first: int() of a huge float would overflow
            n = self.n
            i = int(ax * self._inv_h)
            j = int(ay * self._inv_h)
            if i < n and j < n:
                c = self._cells[j * n + i]
                if c == 1 or (c > 1 and in_region1(self.params, ax, ay) is not None):
                    return FORWARD if y > 0.0 else BACKWARD
        return CW if (x > 0.0) == (y > 0.0) else CCW
