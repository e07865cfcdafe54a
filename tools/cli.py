"""The workshop's ``ddr-pursuit``: the product's command line plus the checkout-only commands.

``tools/ddr-pursuit`` runs this module. It is the installed ``ddr-pursuit`` with ``check``
added (the numerical studies of docs/theory-check.md live in ``tools/``, which is not in the
wheel); every other command is the product's own.
"""
from __future__ import annotations

import sys

from ddr_pursuit.runtime import cli

#: checkout-only commands: name -> (module, one-line help)
WORKSHOP_COMMANDS: dict[str, tuple[str, str]] = {
    "check": ("tools.commands.check", "compare the analytic capture solution with an independent numerical one"),
}


def main(argv: list[str] | None = None) -> int:
    """Run one command [exit status]: the product's, or one of :data:`WORKSHOP_COMMANDS`."""
    for name, entry in WORKSHOP_COMMANDS.items():
        cli.COMMANDS.setdefault(name, entry)
    return cli.main(argv)


if __name__ == "__main__":
    sys.exit(main())
