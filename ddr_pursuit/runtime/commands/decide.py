"""``ddr-pursuit decide {track,band,capture}``: who wins from one state, and the optimal control."""
from __future__ import annotations

import importlib

HELP = "who wins from a state, and the optimal control (track | band | capture)"

#: game -> (module, add-arguments function, main function)
_GAMES = {
    "track": ("ddr_pursuit.runtime.commands.decide_track", "add_track_arguments", "main_track",
              "chapter 3: tracking at constant distance L"),
    "band": ("ddr_pursuit.runtime.commands.decide_track", "add_band_arguments", "main_band",
             "chapter 4: tracking at a bounded variable distance"),
    "capture": ("ddr_pursuit.runtime.commands.decide_capture", "add_arguments", "main",
                "chapter 6: time-optimal capture at distance l"),
}


def add_arguments(parser) -> None:
    sub = parser.add_subparsers(dest="game", required=True, metavar="{track,band,capture}")
    for game, (mod, add, _main, help_) in _GAMES.items():
        p = sub.add_parser(game, help=help_, description=help_)
        p.error = parser.error  # one line + exit 2, as the top-level parser
        getattr(importlib.import_module(mod), add)(p)


def main(args) -> int:
    mod, _add, fn, _help = _GAMES[args.game]
    return getattr(importlib.import_module(mod), fn)(args)
