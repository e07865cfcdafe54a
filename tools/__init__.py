"""Command-line tools: the ``ddr-pursuit`` CLI, profiler, benchmarks, checks."""
