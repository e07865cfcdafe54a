"""Optional test dependencies: skipped on a developer's machine without them, a failure under CI.

CI (``CI=true``) installs the dev extra, so a missing ``cyclonedds`` there is a broken install, and 108
ROS 2 tests skipping quietly would hide it. Use ``need("cyclonedds")`` instead of ``pytest.importorskip``.
"""
from __future__ import annotations

import importlib
import os
from types import ModuleType

import pytest

__all__ = ["need"]


def need(module: str) -> ModuleType:
    """``module`` imported; without it a skip, or under ``CI=true`` an error naming the missing module."""
    if os.environ.get("CI") != "true":
        return pytest.importorskip(module)
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise ImportError(f"CI=true: {module} is a dev-extra dependency and cannot be imported ({e}): "
                          "the ROS 2 tests must run in CI, not skip") from e
