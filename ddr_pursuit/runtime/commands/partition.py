"""``ddr-pursuit partition``: draw the partition of the reduced space (Fig. 6.5/6.7, or Fig. 4.1)."""
from __future__ import annotations

from ddr_pursuit.runtime.cli import LENGTH, SPEED, bounded, png_path
from ddr_pursuit.runtime.progress import bar

HELP = "draw the partition of the reduced space with the value as contours (capture: Fig. 6.5/6.7, band: Fig. 4.1)"


def add_arguments(parser) -> None:
    parser.add_argument("--game", choices=("capture", "band"), default="capture",
                        help="capture (chapter 6, default) or band (chapter 4)")
    parser.add_argument("--vp", type=SPEED, default=1.0, help="pursuer max speed [m/s] (default 1)")
    parser.add_argument("--ve", type=SPEED, default=0.5, help="evader max speed [m/s] (default 0.5)")
    parser.add_argument("--b", type=LENGTH, default=1.0, help="half track of the robot [m] (default 1)")
    parser.add_argument("--l", type=LENGTH, default=1.0, help="capture distance [m] (capture; default 1)")
    parser.add_argument("--L-min", dest="L_min", type=LENGTH, default=None,
                        help="band: smallest allowed distance [m] (default b)")
    parser.add_argument("--L-max", dest="L_max", type=LENGTH, default=None,
                        help="band: largest allowed distance [m] (default 4 b)")
    parser.add_argument("--extent", type=bounded(0, 1e3, "m", lo_open=True), default=None,
                        help="half width of the drawn square [m] (default: chosen from the parameters)")
    parser.add_argument("--out", type=png_path, default="partition.png",
                        help="output PNG path (default partition.png; a missing folder below the current one is created)")


def main(args) -> int:
    from ddr_pursuit.runtime.plots import require
    require("the partition picture (the command's only output)")  # exit 2 before any work
    if args.game == "capture":
        from ddr_pursuit.controller.params import CaptureParams
        from ddr_pursuit.runtime.plots.partition_capture import plot_capture_partition

        params = CaptureParams(args.vp, args.ve, args.b, args.l)
        kwargs = {} if args.extent is None else {"extent": args.extent}
        with bar(1, "partition grid") as b:  # on a terminal's stderr only (ddr_pursuit.runtime.progress)
            plot_capture_partition(params, args.out, progress=b, **kwargs)
    else:
        from ddr_pursuit.controller.params import BandParams
        from ddr_pursuit.runtime.plots.partition_band import plot_band_partition

        lo = args.b if args.L_min is None else args.L_min
        hi = 4.0 * args.b if args.L_max is None else args.L_max
        band = BandParams(args.vp, args.ve, args.b, lo, hi)
        kwargs = {} if args.extent is None else {"extent": args.extent}
        plot_band_partition(band, args.out, **kwargs)
    print(f"wrote {args.out}")
    return 0
