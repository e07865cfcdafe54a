"""How a record writes a value: None members left out, non-finite floats as "no value", options as plain JSON.

Kept apart from :mod:`.record_format` (the channels and their schemas) so a channel's own module, such as
:mod:`.record_game`, can use them without importing the schemas that import it.
"""
from __future__ import annotations

import math
from dataclasses import fields, is_dataclass

__all__ = ["finite", "jsonable", "prune"]


def prune(obj):
    """``obj`` with every None member of its (nested) objects left out: how a record writes "no valid value"."""
    if isinstance(obj, dict):
        return {k: prune(v) for k, v in obj.items() if v is not None}
    return obj


def finite(v: float):
    return v if v == v and v not in (math.inf, -math.inf) else None


def jsonable(obj, depth: int = 0):
    """Options / scenario objects as plain JSON values (dataclasses by field, NaN as null, the rest as str)."""
    if depth > 8:
        return str(obj)
    if is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: jsonable(getattr(obj, f.name), depth + 1) for f in fields(obj)}
    if isinstance(obj, dict):
        return {str(k): jsonable(v, depth + 1) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v, depth + 1) for v in obj]
    if isinstance(obj, float):
        return finite(obj)
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    return str(obj)
