"""docs/guide.md shows ``config check examples/odrive-can.toml`` verbatim: the block is what the command prints
today (so a new key or a changed count shows here, not to a reader following the guide)."""
from __future__ import annotations

from ddr_pursuit.runtime.cli import main


def _doc_block() -> list[str]:
    text = open("docs/guide.md").read()
    start = text.index("examples/odrive-can.toml: valid\n")
    return text[start:text.index("```", start)].splitlines()


def test_the_guides_config_check_block_is_what_the_command_prints(capsys):
    assert main(["config", "check", "examples/odrive-can.toml"]) == 0
    out = capsys.readouterr().out.splitlines()
    # the guide's command adds --plot: its one extra line names the picture
    doc = [ln for ln in _doc_block() if not ln.startswith("  partition picture: ")]
    assert doc == out
