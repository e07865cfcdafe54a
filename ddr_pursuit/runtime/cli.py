"""``ddr-pursuit``: dispatcher for the sub-commands in :mod:`ddr_pursuit.runtime.commands`.

Exit status: 0 success, 1 the command ran but failed its job, 2 bad input
(one line on stderr, never a traceback).
"""
from __future__ import annotations

import argparse
import importlib
import math
import os
import re
import sys

#: command name -> (module, one-line help). Imported lazily.
COMMANDS: dict[str, tuple[str, str]] = {
    "decide": ("ddr_pursuit.runtime.commands.decide", "who wins from a state, and the optimal control (track | band | capture)"),
    "partition": ("ddr_pursuit.runtime.commands.partition", "draw the partition of the reduced space with the value as contours"),
    "sim": ("ddr_pursuit.sim.commands.sim", "run a SIL scenario (controller + simulated robot + evader), lockstep"),
    "run": ("ddr_pursuit.runtime.commands.run", "run the controller loop against drives over CAN or an autopilot over MAVLink"),
    "profile": ("ddr_pursuit.sim.commands.profile", "run the fixed-rate loop and report jitter, lateness, compute time, allocations"),
    "config": ("ddr_pursuit.runtime.commands.config", "check a robot file (the robot and game it describes) or print a template"),
    "bringup": ("ddr_pursuit.runtime.commands.bringup", "bench check with the wheels in the air: polarity, gear, latency, drive-side stop"),
    "replay": ("ddr_pursuit.runtime.commands.replay", "summarise and draw a run record (MCAP) written by `run --record`"),
}

#: commands of the source checkout's workshop (``tools/cli.py``), not in the wheel: name -> how to run it
CHECKOUT_ONLY: dict[str, str] = {"check": "tools/ddr-pursuit check ... from a source checkout"}


def version() -> str:
    """The installed distribution's version (the source tree's pyproject when not installed)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version
    try:
        return dist_version("ddr-pursuit")
    except PackageNotFoundError:
        return "unknown (not installed)"


class UsageError(ValueError):
    """Bad command-line input; reported as one line with exit status 2."""


#: largest magnitude any plain numeric option takes [-]: beyond it the arithmetic of the
#: games (squares of lengths, products of speeds and times) leaves the float range it was checked in
MAGNITUDE_MAX = 1e6


def finite_float(text: str) -> float:
    """argparse type: a finite float of magnitude at most :data:`MAGNITUDE_MAX` (else exit 2)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    if abs(v) > MAGNITUDE_MAX:
        raise argparse.ArgumentTypeError(f"{text!r} is outside [-{MAGNITUDE_MAX:g}, {MAGNITUDE_MAX:g}]")
    return v


def json_safe(obj):
    """NaN/inf -> None recursively (numpy scalars included), so that ``--json`` output is strict JSON."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, bool) or obj is None or isinstance(obj, (int, str)):
        return obj
    if isinstance(obj, float) or hasattr(obj, "item"):
        try:
            v = float(obj)
        except (TypeError, ValueError):
            return obj
        return v if math.isfinite(v) else None
    return obj



def bounded(lo: float, hi: float, unit: str = "", *, integer: bool = False, lo_open: bool = False):
    """argparse type: a number in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``), the bound in the message.

    Every numeric option is bounded to what the program can do: a run of 1e308 s, a
    grid step of 1e-9 m or a component id of 300 is refused at parse time (exit 2).
    """
    kind = "an integer" if integer else "a number"
    left = "(" if lo_open else "["
    rng = f"{left}{lo:g}, {hi:g}]" + (f" {unit}" if unit else "")

    def parse(text: str):
        try:
            v = int(text, 0) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind} (expected {kind} in {rng})") from None
        if not (math.isfinite(v) and (lo < v if lo_open else lo <= v) and v <= hi):
            raise argparse.ArgumentTypeError(f"{text!r} is outside {rng}")
        return v
    parse.__name__ = "integer" if integer else "number"
    return parse


#: physical bounds of the command-line games: speeds [m/s], lengths [m], coordinates [m], seeds
def output_path(text: str) -> str:
    """argparse type: a file to write. A missing folder is created only below the current directory
    (``out/p.png`` as the README writes it); anywhere else it must exist (nothing is created outside
    what was named, nor above the working directory)."""
    path = os.path.abspath(text)
    if not text or text.endswith(os.sep) or os.path.isdir(path):
        raise argparse.ArgumentTypeError(f"{text!r} is a directory, not a file name")
    folder = os.path.dirname(path)
    if not os.path.isdir(folder):
        rel = os.path.relpath(folder)
        if os.path.isabs(text) or rel == os.pardir or rel.startswith(os.pardir + os.sep):
            raise argparse.ArgumentTypeError(f"{text!r}: directory {folder!r} does not exist "
                                             "(only a folder below the current one is created)")
        try:
            os.makedirs(folder, exist_ok=True)
        except OSError as e:
            raise argparse.ArgumentTypeError(f"{text!r}: cannot create {rel!r}: {e.strerror}") from None
    return text


def png_path(text: str) -> str:
    """argparse type: an :func:`output_path` ending in ``.png`` (the path written is the path reported)."""
    text = output_path(text)
    if not text.lower().endswith(".png"):
        raise argparse.ArgumentTypeError(f"{text!r}: must name a .png file")
    return text


SPEED = bounded(1e-3, 100.0, "m/s", lo_open=False)
LENGTH = bounded(1e-3, 1000.0, "m")
COORD = bounded(-1e4, 1e4, "m")
SEED = bounded(0, 2**32 - 1, integer=True)

#: a negative number, exponent included ("-1e-3"): a value, not an option
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


class _Parser(argparse.ArgumentParser):
    def __init__(self, *a, **kw) -> None:
        super().__init__(*a, **kw)
        self._negative_number_matcher = _NEGATIVE_NUMBER  # argparse's own misses "-1e-3"

    def error(self, message: str):  # one line, exit 2, no usage dump
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _top_help() -> str:
    width = max(len(n) for n in COMMANDS)
    lines = ["usage: ddr-pursuit COMMAND [options]   (ddr-pursuit COMMAND --help; ddr-pursuit --version)", "",
             "commands:"]
    lines += [f"  {n:<{width}}  {h}" for n, (_, h) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    own = argv is None  # the process's own command line (the console script), not a caller in-process
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_top_help())
        return 0 if argv else 2
    if argv[0] in ("-V", "--version"):
        print(f"ddr-pursuit {version()}")
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS and name in CHECKOUT_ONLY:
        sys.stderr.write(f"ddr-pursuit: error: {name!r} is a workshop command: run {CHECKOUT_ONLY[name]}\n")
        return 2
    if name not in COMMANDS:
        sys.stderr.write(f"ddr-pursuit: error: unknown command {name!r} (one of: {', '.join(COMMANDS)})\n")
        return 2
    from ddr_pursuit.controller.signals import Terminated, exit_status, process_handlers
    try:
        # SIGTERM/SIGHUP outside a session: exit 128 + N, not the default kill (argv None: the process's own)
        with process_handlers(final=own):
            return _command(name, rest)
    except Terminated as e:
        return exit_status(e.signum)


def _command(name: str, rest: list[str]) -> int:
    """Run command ``name`` with arguments ``rest``; its exit status, every error on one line."""
    module = importlib.import_module(COMMANDS[name][0])
    parser = _Parser(prog=f"ddr-pursuit {name}", description=module.HELP)
    module.add_arguments(parser)
    try:
        args = parser.parse_args(rest)
        return int(module.main(args) or 0)
    except SystemExit as e:
        return int(e.code or 0) if isinstance(e.code, int) else 2
    except ValueError as e:  # ParameterError, StateError, UsageError ... are ValueErrors
        sys.stderr.write(f"ddr-pursuit {name}: error: {e}\n")
        return 2
    except (FileNotFoundError, NotADirectoryError, IsADirectoryError, PermissionError) as e:
        # an output path (--out, --plot) that cannot be written is bad input too: one line, no traceback
        sys.stderr.write(f"ddr-pursuit {name}: error: {e}\n")
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `ddr-pursuit ... | head`: the reader left, not an error of ours
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
