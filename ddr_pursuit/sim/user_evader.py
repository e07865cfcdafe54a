"""Load a user's own evader strategy from a Python file: ``path/to/file.py:ClassName``.

The class implements the strategy interface of :class:`sim.evaders.EvaderStrategy`:
``__init__(ctx, **options)`` with an :class:`sim.evaders.EvaderContext` (``ve_max``,
``vp_max`` [m/s], ``b``, ``l`` [m], ``seed``, the configured ``capture_game`` /
``track_game``), ``reset()`` before each run and ``velocity(obs) -> (vx, vy)`` [m/s] in
the world frame from an :class:`sim.evader.Observation`; optionally a ``mode`` label.
Subclassing ``EvaderStrategy`` gives ``reset``, ``mode`` and ``_at(heading)`` for free.
Every failure (no such file, not Python, no such class, not a strategy) is one
``ParameterError`` naming the spec.
"""
from __future__ import annotations

import importlib.util
import os

from ddr_pursuit.controller.errors import ParameterError

__all__ = ["is_user_spec", "load_user_evader"]


def is_user_spec(name: str) -> bool:
    """True for ``something.py:Name`` (a file and a class), the only user-evader form."""
    path, sep, cls = name.rpartition(":")
    return bool(sep) and path.endswith(".py") and bool(cls)


def load_user_evader(spec: str):
    """The class named by ``spec`` = ``path/to/file.py:ClassName`` (checked to be a strategy)."""
    path, _, cls_name = spec.rpartition(":")
    if not os.path.isfile(path):
        raise ParameterError(f"evader {spec!r}: no such file {path!r}")
    mod_name = "ddr_user_evader_" + os.path.splitext(os.path.basename(path))[0]
    try:
        mspec = importlib.util.spec_from_file_location(mod_name, path)
        if mspec is None or mspec.loader is None:
            raise ImportError("no loader for this file")
        module = importlib.util.module_from_spec(mspec)
        mspec.loader.exec_module(module)
    except Exception as e:  # a user's file may fail in any way: one line, never a traceback
        raise ParameterError(f"evader {spec!r}: cannot load {path!r} ({type(e).__name__}: {e})") from None
    cls = getattr(module, cls_name, None)
    if not isinstance(cls, type):
        raise ParameterError(f"evader {spec!r}: {path!r} has no class {cls_name!r}")
    if not callable(getattr(cls, "velocity", None)):
        raise ParameterError(f"evader {spec!r}: {cls_name} has no velocity(obs) method (see sim.evaders.EvaderStrategy)")
    return cls
