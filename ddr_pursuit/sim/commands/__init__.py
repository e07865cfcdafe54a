"""``ddr-pursuit sim`` and ``profile``: the command-line entries that run on the SIL plant."""
