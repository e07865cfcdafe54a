"""``python -m ddr_pursuit``: the product's command line (``ddr_pursuit.runtime.cli``)."""
from ddr_pursuit.runtime.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
