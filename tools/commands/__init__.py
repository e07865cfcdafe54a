"""Workshop sub-commands (``tools/ddr-pursuit check``): need a source checkout, not in the wheel."""
