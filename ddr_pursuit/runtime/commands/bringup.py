"""``ddr-pursuit bringup``: bench check of a robot's drives with the wheels in the air.

Examples::

    ddr-pursuit bringup --config robot.toml                   # the real drives (the operator watches)
    ddr-pursuit bringup --config examples/odrive-can.toml --sil
    ddr-pursuit bringup --config examples/cia402-base.toml --sil --sil-fault wrong-sign-left --json

Spins each wheel slowly in turn, reads the encoders back (tracking, latency, the other
wheel still), asks whoever watches the wheels which way and how far they turned
(direction, gear ratio: a motor-side encoder cannot tell), stops feeding setpoints and
watches the drives stop by themselves, then stops and disarms. A MAVLink robot file checks
the autopilot instead (``--sil``: the simulated Rover; ``--mavlink-arm``: GUIDED and armed by
us, as ``run --mavlink-arm``). docs/bringup.md says what each check does and what to change
when it fails.

Exit status: 0 every check passed (or was skipped), 1 a check failed, 2 bad input
(file, option, bus; one line on stderr), 128 + N when signal N ended it (the stop is on the
wire first).
"""
from __future__ import annotations

import json
import sys

from ddr_pursuit.runtime.cli import UsageError, bounded, json_safe

HELP = ("bench check (PASS/FAIL table): CAN drives with the wheels in the air (polarity, gear ratio, latency, "
        "drive-side stop); a MAVLink autopilot (heartbeat, mode, armed, origin, streams, limits, step response)")


def add_arguments(parser) -> None:
    from ddr_pursuit.runtime.bringup.can_rig import FAULTS
    parser.add_argument("--config", required=True, metavar="FILE", help="robot file (TOML)")
    parser.add_argument("--sil", action="store_true", help="against the emulated drives on a virtual bus")
    parser.add_argument("--sil-fault", choices=FAULTS, default="none",
                        help="with --sil: make the emulated robot differ from its file (default none)")
    parser.add_argument("--json", action="store_true", help="print one JSON object (no questions, no progress)")
    parser.add_argument("--speed-fraction", type=bounded(0.01, 0.5), default=0.1, metavar="F",
                        help="test wheel speed as a fraction of the top wheel speed Vp/r (default 0.1)")
    parser.add_argument("--hold", type=bounded(0.2, 30.0, "s"), default=1.0, metavar="S",
                        help="how long each wheel holds the test speed [s] (default 1)")
    parser.add_argument("--tolerance", type=bounded(1.0, 100.0, "%"), default=10.0, metavar="PCT",
                        help="allowed speed and gear ratio error [%%] (default 10)")
    parser.add_argument("--no-step-response", action="store_true",
                        help="leave out the step-response test (CAN: steps of up to 60 %% of the top wheel speed; "
                        "MAVLink: a speed step and a pivot)")
    parser.add_argument("--mavlink-arm", action="store_true",
                        help="MAVLink: switch the vehicle to GUIDED and arm it, as run --mavlink-arm does")
    parser.add_argument("--mavlink-arm-timeout", type=bounded(0, 600, "s", lo_open=True), default=30.0, metavar="S",
                        help="--mavlink-arm: give up after this long [s] (default 30)")
    parser.add_argument("--no-ask", action="store_true",
                        help="real drives: do not ask the operator (the direction and gear checks SKIP)")


def _observer(args):
    from ddr_pursuit.runtime.bringup.observers import NoObserver, OperatorObserver, SimObserver
    if args.sil:
        return SimObserver()
    if args.json or args.no_ask or not sys.stdin.isatty():
        return NoObserver()
    return OperatorObserver()


def _say(args):
    if args.json or not sys.stderr.isatty():
        return lambda text: None
    return lambda text: (sys.stderr.write(f"bringup: {text}\n"), sys.stderr.flush())


def main(args) -> int:
    from ddr_pursuit.controller.session import Terminated, exit_status
    from ddr_pursuit.runtime.bringup.can_steps import Settings
    from ddr_pursuit.runtime.bringup.checks import as_json, table
    from ddr_pursuit.runtime.bringup.checks import exit_status as checks_status
    from ddr_pursuit.runtime.bringup.session import run_bringup
    from ddr_pursuit.runtime.robotfile import load
    if args.sil_fault != "none" and not args.sil:
        raise UsageError(f"--sil-fault {args.sil_fault}: needs --sil")
    try:
        rf = load(args.config)
    except OSError as e:
        sys.stderr.write(f"ddr-pursuit bringup: error: {args.config!r}: {e.strerror or e}\n")
        return 2
    settings = Settings(speed_fraction=args.speed_fraction, hold_s=args.hold, tolerance_pct=args.tolerance,
                        step_response=not args.no_step_response)
    try:
        res = run_bringup(rf, sil=args.sil, fault=args.sil_fault, settings=settings, observer=_observer(args),
                          say=_say(args), arm_s=args.mavlink_arm_timeout if args.mavlink_arm else None)
    except Terminated as e:
        sys.stderr.write(f"ddr-pursuit bringup: signal {e.signum}: zero and disarm sent, stopped\n")
        return exit_status(e.signum)
    except KeyboardInterrupt:
        sys.stderr.write("ddr-pursuit bringup: interrupted: zero and disarm sent, stopped\n")
        return 130
    checks = res["checks"]
    status = checks_status(checks)
    if args.json:
        out = {k: v for k, v in res.items() if k != "checks"}
        print(json.dumps(json_safe({**out, "status": status, "checks": as_json(checks)}), allow_nan=False))
    else:
        sim = "simulated autopilot" if res["drive"] == "mavlink" else "emulated drives"
        real = "the autopilot" if res["drive"] == "mavlink" else "real drives, wheels in the air"
        where = f"{sim} (--sil" + (f", fault {args.sil_fault})" if args.sil_fault != "none" else ")")
        print(f"bring-up of {res['source']}: {res['drive']} on {res['bus']}, {where if args.sil else real}")
        print(table(checks))
        if res.get("paste"):
            print("\nidentified response, to paste into the robot file:")
            print("\n".join(res["paste"]))
    return status
