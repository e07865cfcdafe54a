"""Figures of the thesis drawn from the controller's closed forms (matplotlib, Agg).

matplotlib is optional (the ``[plot]`` extra; the wheel's default install has
none), so importing this package does not import it. A command whose plot is
one of several results (``run``, ``sim``, ``config check``, ``profile``,
``check capture``) calls :func:`skipped` first: without matplotlib it says so
in one warning line on stderr and goes on, with its normal exit status -- a
skipped optional plot is not a failure. A command that has no other job
(``partition``) calls :func:`require` instead: a clear error, exit 2.
"""
from __future__ import annotations

import sys

__all__ = ["PLOT_HINT", "available", "skipped", "require"]

#: what replaces a plot without matplotlib (after ``ddr-pursuit COMMAND: warning: ``)
PLOT_HINT = "plot not written: matplotlib is not installed (pip install 'ddr-pursuit[plot]')"


def available() -> bool:
    """True if matplotlib can be imported (the ``[plot]`` extra)."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def skipped(command: str) -> bool:
    """True, after one warning line on stderr naming the extra to install, if ``ddr-pursuit command``'s
    optional plot must be skipped (no matplotlib); False if it can be drawn."""
    if available():
        return False
    sys.stderr.write(f"ddr-pursuit {command}: warning: {PLOT_HINT}\n")
    return True


def require(what: str) -> None:
    """ValueError (one line, exit 2 through the command line) if ``what`` (a picture that is the command's
    whole output) cannot be drawn for want of matplotlib."""
    if not available():
        raise MissingPlotLibrary(f"{what} needs matplotlib, which is not installed (pip install "
                                 f"'ddr-pursuit[plot]')")


class MissingPlotLibrary(ValueError):
    """The optional plotting library is missing and the picture was the only thing asked for."""
