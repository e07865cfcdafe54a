"""An example out-of-tree ddr-pursuit plug-in (entry points in this package's pyproject.toml)."""
