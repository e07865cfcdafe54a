"""One module per ``ddr-pursuit`` sub-command.

Each module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``main(args) -> int``. Modules are imported only when their command runs, so
``ddr-pursuit decide`` never pays for matplotlib or python-can.
"""
