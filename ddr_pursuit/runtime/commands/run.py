"""``ddr-pursuit run``: the controller loop against drives over CAN, an autopilot over MAVLink, or the plant.

Examples::

    ddr-pursuit run --sil                                   # virtual CAN, emulated ODrives, capture-default
    ddr-pursuit run --sil --can socketcan:vcan0 --drive cia402 --json
    ddr-pursuit run --can socketcan:can0 --drive odrive --nodes 0,1 --bitrate 500000
    ddr-pursuit run --sil --mavlink udpin:127.0.0.1:14550
    ddr-pursuit run --transport plant --scenario fig4.2     # in-process plant, no bus
    ddr-pursuit run --transport ros2 --ros2-domain 7         # ROS 2: /target + /odom in, /cmd_vel out
    ddr-pursuit run --config robot.toml                      # a robot file (docs/robot-file.md); flags override it
    ddr-pursuit run --config robot.toml --target udp          # target positions from a perception process

With ``--sil`` the other side is simulated (emulated drives on the bus, or the
simulated autopilot as a child process); without it, real drives must answer on
``--can`` / a real autopilot on ``--mavlink``. The CAN and plant evader is the
scenario's simulated one, or (``--target udp``) datagrams from a perception
process (:mod:`bridge.target.udp`). ``--config FILE`` reads a robot file
(geometry, gearing, wheel directions, game, target, transport); every flag
given on the command line overrides the file's key. The summary is printed
first, the plot written after it.
Exit status: 0 the run ended normally, 1 it halted (drive fault, bus errors, no
autopilot, a dead simulated autopilot) or an output could not be written,
2 bad input, 128 + N when signal N ended it (130 SIGINT, 143 SIGTERM, 129 SIGHUP);
every one of them after the stop went out.
"""
from __future__ import annotations

import argparse
import importlib.util
import math
import os
import sys

from ddr_pursuit.runtime.cli import UsageError, bounded, png_path

HELP = "run the controller loop against drives over CAN, an autopilot over MAVLink, or the in-process plant"
DEFAULT_SIL_BUS = "virtual:ddr-sil"
DEFAULT_PLOT = "out/run-sil.png"
_SYSID = bounded(1, 255, integer=True)


def add_arguments(parser) -> None:
    """Declare every ``run`` option, grouped by transport (one declarative list, read top to bottom)."""
    from ddr_pursuit.runtime import TRANSPORTS
    from ddr_pursuit.runtime.session_run import MAX_RATE_HZ, MAX_SECONDS

    t = parser.add_mutually_exclusive_group()
    t.add_argument("--can", metavar="IFACE:CHANNEL",
                   help="CAN bus: socketcan:vcan0, socketcan:can0, virtual:NAME or any python-can iface:channel")
    t.add_argument("--mavlink", metavar="URL", help="MAVLink connection, e.g. udpin:127.0.0.1:14550")
    parser.add_argument("--transport", choices=tuple(TRANSPORTS), default=None,
                        help="transport (default: mavlink with --mavlink, else can)")
    parser.add_argument("--sil", action="store_true",
                        help=f"also start the simulated side (drives + robot, or the autopilot; default bus {DEFAULT_SIL_BUS})")
    parser.add_argument("--scenario", default="capture-default", help="scenario name (default capture-default)")
    parser.add_argument("--seconds", type=bounded(0, MAX_SECONDS, "s", lo_open=True), default=None,
                        help="run length [s] (default: the scenario's)")
    parser.add_argument("--rate", type=bounded(1, MAX_RATE_HZ, "Hz"), default=None,
                        help="control rate [Hz] (default 100; MAVLink on a serial radio 25)")
    parser.add_argument("--sim-time", "--lockstep", dest="lockstep", action="store_true",
                        help="with --sil: simulated time, lockstep with the simulated side (results independent of CPU load)")
    parser.add_argument("--seed", type=bounded(0, 2**32 - 1, integer=True), default=0,
                        help="seed of the evader, encoder noise and frame loss")
    parser.add_argument("--evader", default=None, help="evader strategy (overrides the scenario's)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout when the run ends")
    parser.add_argument("--plot", metavar="PNG", type=png_path, default=None,
                        help=f"write the trajectory plot (CAN --sil default: {DEFAULT_PLOT})")
    parser.add_argument("--no-plot", action="store_true", help="do not write a plot")
    _add_robot_arguments(parser)
    _add_can_arguments(parser)
    _add_mavlink_arguments(parser)
    _add_ros2_arguments(parser)
    _mark_defaults(parser)


def _add_can_arguments(parser) -> None:
    """The CAN options (drives, nodes, bitrate, arming, the SIL's fault injection)."""
    from ddr_pursuit.bridge.can.drive import drive_names

    g = parser.add_argument_group("CAN (with --can, or --sil without --mavlink)")
    g.add_argument("--drive", choices=drive_names(), default="odrive", help="motor-driver profile")
    g.add_argument("--nodes", metavar="LEFT,RIGHT", default=None,
                   help="node ids of the left and right drive (default: the profile's)")
    g.add_argument("--bitrate", type=bounded(10_000, 8_000_000, "bit/s", integer=True), default=1_000_000,
                   help="nominal bitrate for the bus-load figure [bit/s]")
    g.add_argument("--arm-timeout", type=bounded(0, 60, "s", lo_open=True), default=3.0,
                   help="drives must arm within this [s]")
    g.add_argument("--allow-no-drive-stop", action="store_true",
                   help="arm drives whose own stop (ODrive watchdog) is not verified: if this process dies, "
                        "the wheels may keep turning")
    g.add_argument("--drop", type=bounded(0, 0.99, "-"), default=0.0,
                   help="SIL: fraction of frames the drive side loses, seeded [-] (fault injection)")


def _add_mavlink_arguments(parser) -> None:
    """The MAVLink options (ids, signing, peer, timeouts, rate, arming, origin, the vehicle's limits)."""
    m = parser.add_argument_group("MAVLink (with --mavlink URL)")
    m.add_argument("--target-sysid", type=_SYSID, default=1, help="autopilot system id (1..255, default 1)")
    m.add_argument("--target-compid", type=bounded(0, 255, integer=True), default=1,
                   help="autopilot component id (0..255, default 1)")
    m.add_argument("--evader-sysid", type=bounded(0, 255, integer=True), default=2,
                   help="system id publishing the evader's position (0..255, 0 none; default 2)")
    m.add_argument("--signing-key-file", default=None,
                   help="file with the 32-byte MAVLink 2 signing key (raw or 64 hex digits, mode 600)")
    m.add_argument("--require-signed-inputs", action="store_true",
                   help="with a key: refuse unsigned heartbeat / pose / evader / origin (the default; kept "
                        "for old scripts)")
    m.add_argument("--allow-unsigned-inputs", action="store_true",
                   help="with a key: accept unsigned heartbeat / pose / evader / origin (an unsigned router)")
    m.add_argument("--mavlink-peer", metavar="HOST:PORT", default=None,
                   help="udpin: send only to this address (default: the autopilot's, from its heartbeat)")
    m.add_argument("--heartbeat-timeout", type=bounded(0, 60, "s", lo_open=True), default=3.0,
                   help="halt after this long without an autopilot heartbeat [s] (default 3)")
    m.add_argument("--pose-timeout", type=bounded(0, 60, "s", lo_open=True), default=0.5,
                   help="halt after this long without a pose [s] (default 0.5)")
    m.add_argument("--allow-not-guided", action="store_true",
                   help="send motion setpoints even if the autopilot is not in GUIDED/OFFBOARD")
    m.add_argument("--mavlink-rate", dest="rate", type=bounded(1, 1000, "Hz"), default=argparse.SUPPRESS,
                   help="alias of --rate for MAVLink (at most 1000 Hz)")
    m.add_argument("--connect-timeout", type=bounded(0, 3600, "s", lo_open=True), default=20.0,
                   help="give up if no heartbeat + pose + evader within this time [s] (default 20)")
    m.add_argument("--mavlink-arm", action="store_true",
                   help="switch the vehicle to GUIDED and arm it at connect (default: refuse a disarmed or "
                        "not-GUIDED vehicle with the reason)")
    m.add_argument("--mavlink-arm-timeout", type=bounded(0, 600, "s", lo_open=True), default=30.0,
                   help="--mavlink-arm: give up after this long [s] (default 30; the EKF may need it)")
    m.add_argument("--halt-limit", type=bounded(0, 3600, "s", lo_open=True), default=5.0,
                   help="end the run (exit 1) when a halt (pose, heartbeat, origin lost) lasts this long [s] "
                        "(default 5)")
    m.add_argument("--mavlink-origin", metavar="LAT,LON", type=_lat_lon, default=None,
                   help="set the autopilot's EKF origin here at connect if it has none (indoors, no GPS) [deg]; "
                        "a southern latitude with '=': --mavlink-origin=-35.36,149.17")
    m.add_argument("--ignore-vehicle-limits", action="store_true",
                   help="do not read the vehicle's WP_SPEED / ATC_* limits nor clip setpoints to them")


def _add_robot_arguments(parser) -> None:
    from ddr_pursuit.runtime.options import ON_CAPTURE, TargetOptions
    from ddr_pursuit.runtime.targets import TARGETS
    d = TargetOptions()
    g = parser.add_argument_group("robot file, target source, continuous operation")
    g.add_argument("--config", metavar="FILE", default=None,
                   help="robot file (TOML, docs/robot-file.md; `ddr-pursuit config example` prints one)")
    g.add_argument("--target", choices=tuple(TARGETS), default=d.source,
                   help="target source on CAN and plant runs: sim (the scenario's evader, default), udp, mavlink "
                        "(python: only from Python, ddr_pursuit.runtime.background; docs/targets.md)")
    g.add_argument("--udp-host", default=d.host, help=f"--target udp: address to listen on (default {d.host})")
    g.add_argument("--udp-port", type=bounded(1, 65535, integer=True), default=d.port,
                   help=f"--target udp: port to listen on (default {d.port})")
    g.add_argument("--target-mavlink", metavar="URL", default=d.mavlink_url,
                   help=f"--target mavlink: link the target's messages arrive on (default {d.mavlink_url})")
    g.add_argument("--on-capture", choices=ON_CAPTURE, default="end",
                   help="after a capture: end the run (default), hold station, or wait for the next target")
    g.add_argument("--log-level", choices=("debug", "info", "warning", "error"), default="warning",
                   help="logging level on stderr (default warning; info adds a status line about once a second)")
    g.add_argument("--record", metavar="PATH.mcap", type=_mcap_path, default="",
                   help="write a run record of every tick (MCAP; `ddr-pursuit replay PATH.mcap` reads it)")
    g.add_argument("--foxglove-live", metavar="[HOST:]PORT", type=_live_address, default=None,
                   help="serve the record's channels live over Foxglove's WebSocket protocol (needs the [live] "
                        "extra; HOST default 127.0.0.1, this machine only; PORT 0: any free port)")


def _lat_lon(text: str) -> tuple[float, float]:
    """argparse type: ``LAT,LON`` [deg], finite, in range."""
    try:
        lat, lon = (float(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected LAT,LON in degrees") from None
    if not (math.isfinite(lat) and math.isfinite(lon) and -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise argparse.ArgumentTypeError(f"{text!r}: latitude in -90..90, longitude in -180..180 [deg]")
    return lat, lon


def _live_address(text: str):
    """argparse type: ``PORT``, ``HOST:PORT`` or ``[IPv6]:PORT`` as :class:`runtime.options.LiveOptions`
    (the host 127.0.0.1 when none is named: the view never leaves this machine unasked)."""
    from ddr_pursuit.runtime.options import LiveOptions
    host, _, port = str(text).rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    try:
        return LiveOptions(host=host or "127.0.0.1", port=int(port))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected [HOST:]PORT with PORT in 0..65535") from None


def _mcap_path(text: str) -> str:
    """argparse type: "" (no record) or a writable path ending in ``.mcap``."""
    from ddr_pursuit.runtime.cli import output_path
    if text == "":
        return text
    text = output_path(text)
    if not text.lower().endswith(".mcap"):
        raise argparse.ArgumentTypeError(f"{text!r}: must name a .mcap file")
    return text


class _Unset:
    """The default of every ``run`` option: "not on the command line" (a robot file may then set it)."""

    __slots__ = ("value",)

    def __init__(self, value) -> None:
        self.value = value

    def __repr__(self) -> str:
        return repr(self.value)


def _mark_defaults(parser) -> None:
    for action in parser._actions:
        if action.dest != "help" and action.default is not argparse.SUPPRESS:
            action.default = _Unset(action.default)


def _resolve(args):
    """Fill the options the command line did not give: from the robot file (``--config``), else the default.

    Returns (args, the robot file's RunOptions fields or {}). RobotFileError (exit 2) for a bad file."""
    cfg = args.config.value if isinstance(args.config, _Unset) else args.config
    values, fields = {}, {}
    if cfg is not None:
        from ddr_pursuit.runtime.robotfile import load
        from ddr_pursuit.runtime.robotfile.run_defaults import cli_values, run_fields
        try:
            rf = load(cfg)
        except OSError as e:
            raise UsageError(f"--config {cfg!r}: {e.strerror or e}") from None
        from ddr_pursuit.runtime.robotfile.plausible import warnings
        for w in warnings(rf):  # valid but unlike a real robot (a unit mistake?): said before anything moves
            sys.stderr.write(f"ddr-pursuit run: warning: {cfg}: {w}\n")
        _warn_undeclared(rf, cfg)
        values, fields = cli_values(rf), run_fields(rf)
        for dest, check, path in (("plot", png_path, "log.plot"), ("record", _mcap_path, "log.record")):
            if values.get(dest):
                try:  # where the file writes: checked (and a missing folder below here made) at run time
                    values[dest] = check(values[dest])
                except argparse.ArgumentTypeError as e:
                    raise UsageError(f"--config {cfg!r}: {path}: {e}") from None
    for dest, v in vars(args).items():
        if isinstance(v, _Unset):
            setattr(args, dest, values.get(dest, v.value))
    return args, fields


def _warn_undeclared(rf, cfg: str) -> None:
    """The warnings ``config check`` gives about keys the file leaves out, on stderr before anything moves: a
    silent track file whose start the real-wheel check would refuse at the conservative acceleration bound,
    with the bound [rad/s^2] the start needs (the run is not refused: the robot may be faster)."""
    for path, what in rf.undeclared().items():
        if what.startswith("WARNING: "):
            sys.stderr.write(f"ddr-pursuit run: warning: {cfg}: {path} undeclared: {what.removeprefix('WARNING: ')}\n")


def _add_ros2_arguments(parser) -> None:
    from ddr_pursuit.runtime.options import Ros2Options
    d = Ros2Options()
    r = parser.add_argument_group("ROS 2 over DDS, no ROS install (with --transport ros2; needs the [ros2] extra)")
    r.add_argument("--ros2-domain", type=bounded(0, 232, integer=True), default=d.domain_id,
                   help="DDS domain id = ROS_DOMAIN_ID (0..232, default 0); network setup via CYCLONEDDS_URI")
    r.add_argument("--ros2-target-topic", default=d.target_topic, help="target topic (default /target)")
    r.add_argument("--ros2-target-type", choices=("point", "pose"), default=d.target_type,
                   help="geometry_msgs/PointStamped (point, default) or PoseStamped (pose)")
    r.add_argument("--ros2-target-qos", choices=("sensor_data", "default"), default=d.target_qos,
                   help="QoS of the target reader (sensor_data, default: takes reliable and best-effort publishers)")
    r.add_argument("--ros2-odom-topic", default=d.odom_topic,
                   help="nav_msgs/Odometry topic of the robot's pose (default /odom; 'none': targets in the robot "
                        "frame only, capture game only)")
    r.add_argument("--ros2-base-frame", default=d.base_frame, help="the robot's frame id (default base_link)")
    r.add_argument("--ros2-world-frame", default=d.world_frame,
                   help="the odometry's frame id; targets in it are world positions (default odom)")
    r.add_argument("--ros2-cmd-vel-topic", default=d.cmd_vel_topic,
                   help="geometry_msgs/Twist output topic (default /cmd_vel)")
    r.add_argument("--ros2-cmd-vel-qos", choices=("default", "sensor_data"), default=d.cmd_vel_qos,
                   help="QoS of the cmd_vel writer (default: reliable, as diff_drive_controller subscribes)")
    r.add_argument("--ros2-cmd-vel-type", choices=("twist", "stamped"), default="twist",
                   help="geometry_msgs/Twist (default) or TwistStamped (Jazzy's diff_drive_controller; Humble's "
                        "with use_stamped_vel)")
    r.add_argument("--ros2-status-topic", default=d.status_topic,
                   help="diagnostic_msgs/DiagnosticArray status topic, ~1 Hz (default /diagnostics)")
    r.add_argument("--ros2-timeout", type=bounded(0, 60, "s", lo_open=True), default=d.timeout_s,
                   help="a target or pose older than this stops the robot [s] (default 0.5)")
    r.add_argument("--ros2-receive-stamps", action="store_true",
                   help="stamp samples on receipt instead of by their header (publisher clock not synchronised)")
    r.add_argument("--ros2-connect-timeout", type=bounded(0, 3600, "s", lo_open=True), default=d.connect_timeout_s,
                   help="give up if no fresh target and pose within this time [s] (default 10)")


def _ros2_options(args):
    """The ROS 2 options (UsageError without the [ros2] extra: one line, exit 2)."""
    from ddr_pursuit.bridge.ros2 import Ros2Unavailable, require
    from ddr_pursuit.runtime.options import Ros2Options
    try:
        require()
    except Ros2Unavailable as e:
        raise UsageError(f"--transport ros2: {e}") from None
    from ddr_pursuit.bridge.ros2.qos import check_frame, check_topic
    odom = None if str(args.ros2_odom_topic).lower() in ("", "none") else check_topic(args.ros2_odom_topic)
    return Ros2Options(domain_id=args.ros2_domain, target_topic=check_topic(args.ros2_target_topic),
                       target_type=args.ros2_target_type, target_qos=args.ros2_target_qos, odom_topic=odom,
                       base_frame=check_frame(args.ros2_base_frame), world_frame=check_frame(args.ros2_world_frame),
                       cmd_vel_topic=check_topic(args.ros2_cmd_vel_topic), cmd_vel_qos=args.ros2_cmd_vel_qos,
                       cmd_vel_stamped=args.ros2_cmd_vel_type == "stamped",
                       status_topic=check_topic(args.ros2_status_topic), timeout_s=args.ros2_timeout,
                       use_header_stamp=not args.ros2_receive_stamps, connect_timeout_s=args.ros2_connect_timeout)


def options(args):
    """The parsed arguments (and the robot file of ``--config``) as :class:`ddr_pursuit.runtime.RunOptions`
    (UsageError for a bad combination)."""
    from dataclasses import replace

    from ddr_pursuit.bridge.can.drive import drive_class
    from ddr_pursuit.bridge.mavlink.link import check_url
    from ddr_pursuit.runtime import CanOptions, MavlinkOptions, RunOptions

    scenario_given = not isinstance(args.scenario, _Unset)
    can_given = not isinstance(args.can, _Unset)
    target_given = not isinstance(args.target, _Unset)
    args, fields = _resolve(args)
    if scenario_given:
        fields.pop("scenario", None)  # --scenario plays a named scenario, on this robot's wheels
    target = replace(fields.pop("target", None) or _target_default(), source=args.target, host=args.udp_host,
                     port=args.udp_port, mavlink_url=args.target_mavlink)
    if target.source == "python":
        raise UsageError("--target python: the targets come from your own Python code; start the run with "
                         "ddr_pursuit.runtime.background.run_in_background (docs/targets.md, examples/python_target.py)")
    if target.source != "sim" and (args.transport or ("mavlink" if args.mavlink else "can")) not in ("can", "plant"):
        raise UsageError(f"--target {target.source}: only with the can or plant transport (the others bring "
                         f"their own target)")
    _refuse_own_target(target_given, args)

    transport = args.transport or ("mavlink" if args.mavlink else "can")
    if transport == "mavlink" and not args.mavlink:
        raise UsageError("--transport mavlink needs --mavlink URL")
    if transport == "can" and args.can is None and not args.sil:
        raise UsageError("give --can IFACE:CHANNEL (real drives), --sil (simulated drives) or --mavlink URL")
    if args.drop and not args.sil:
        raise UsageError("--drop needs --sil (it drops frames on the simulated drive side)")
    if args.lockstep and not args.sil and transport != "plant":
        raise UsageError("--sim-time needs --sil (real drives and autopilots run on the wall clock)")
    cls = drive_class(args.drive)
    nodes = cls.check_nodes(_nodes(args.nodes)) if args.nodes else None
    # in the SIL the drives are emulated on our private virtual bus, whatever the robot file names (--can wins)
    bus = args.can if args.can and (can_given or not args.sil) else DEFAULT_SIL_BUS
    can = CanOptions(bus=bus, drive=args.drive, nodes=nodes, bitrate=args.bitrate,
                     arm_timeout_s=args.arm_timeout, drop_rate=args.drop,
                     allow_no_drive_stop=args.allow_no_drive_stop)
    mav = MavlinkOptions()
    if args.mavlink:
        check_url(args.mavlink)  # an unknown URL is named as such before the pyserial question
    if args.mavlink and not args.mavlink.startswith(("udp", "tcp")) and importlib.util.find_spec("serial") is None:
        raise UsageError(f"--mavlink {args.mavlink!r}: a serial link needs pyserial, which is not installed")
    if args.mavlink:
        if args.evader_sysid == args.target_sysid:
            raise UsageError(f"--evader-sysid {args.evader_sysid}: must differ from --target-sysid")
        mav = MavlinkOptions(url=check_url(args.mavlink), target_sysid=args.target_sysid,
                             target_compid=args.target_compid, evader_sysid=args.evader_sysid,
                             signing_key_file=args.signing_key_file, require_signed_inputs=args.require_signed_inputs,
                             allow_unsigned_inputs=args.allow_unsigned_inputs, peer=args.mavlink_peer,
                             heartbeat_timeout_s=args.heartbeat_timeout, pose_timeout_s=args.pose_timeout,
                             allow_not_guided=args.allow_not_guided, connect_timeout_s=args.connect_timeout,
                             arm=args.mavlink_arm, arm_timeout_s=args.mavlink_arm_timeout,
                             halt_limit_s=args.halt_limit, ignore_vehicle_limits=args.ignore_vehicle_limits,
                             origin=args.mavlink_origin)
    extra = {"ros2": _ros2_options(args)} if transport == "ros2" else {}
    fields.setdefault("scenario", args.scenario)
    if args.on_capture != "end":
        from ddr_pursuit.runtime.scenario import named
        sc = fields["scenario"]
        game = (named(sc) if isinstance(sc, str) else sc).game
        if game != "capture":
            raise UsageError(f"--on-capture {args.on_capture}: only the capture game ends in a capture "
                             f"(this run plays {game})")
    cfg = args.config.value if isinstance(args.config, _Unset) else args.config
    return RunOptions(transport=transport, seconds=args.seconds, target=target, on_capture=args.on_capture,
                      record=args.record, robot_file=cfg,
                      rate_hz=getattr(args, "rate", None), lockstep=args.lockstep,
                      sil=args.sil or transport == "plant", seed=args.seed, evader=args.evader, can=can, mavlink=mav,
                      **extra, **fields)


def _refuse_own_target(given: bool, args) -> None:
    """``--target sim`` said on the command line of a transport that brings its own target: refused (it would be
    ignored without a word, the robot chasing the transport's target instead)."""
    transport = args.transport or ("mavlink" if args.mavlink else "can")
    if not given or args.target != "sim" or transport in ("can", "plant"):
        return
    own = ("the MAVLink transport reads its target from system mavlink.evader_sysid / --evader-sysid (with --sil "
           "the simulated autopilot publishes the scenario's target there)" if transport == "mavlink" else
           "the ROS 2 transport reads its target from ros2.target_topic / --ros2-target-topic")
    raise UsageError(f"--target sim: only with the can or plant transport: {own}; leave --target out")


def _target_default():
    from ddr_pursuit.runtime.options import TargetOptions
    return TargetOptions()


def _nodes(text: str) -> tuple:
    parts = str(text).split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return tuple(int(p, 0) for p in parts)
    except ValueError:
        raise UsageError(f"--nodes {text!r}: expected two integers LEFT,RIGHT") from None


def _default_plot() -> str | None:
    """The documented default plot, ``out/run-sil.png``: its one folder is ours to create (a path the
    user names must already have its directory); None when even that cannot be made."""
    try:
        os.makedirs(os.path.dirname(DEFAULT_PLOT), exist_ok=True)
    except OSError:
        return None
    return DEFAULT_PLOT


def main(args) -> int:
    from ddr_pursuit.bridge.can.drive import DriveSetupError
    from ddr_pursuit.runtime import run
    from ddr_pursuit.runtime.report import plotting_available, print_summary, write_plot

    opts = options(args)
    log = _logging(args.log_level)
    sc = opts.scenario if isinstance(opts.scenario, str) else opts.scenario.name
    log.info("run: %s over %s (target %s, on capture %s)", sc, opts.transport, opts.target.source, opts.on_capture)
    from ddr_pursuit.runtime import games
    from ddr_pursuit.runtime.progress import bar
    from ddr_pursuit.runtime.scenario import named
    with bar(1, "policy table", quiet=args.json) as pb:  # the table build, on a terminal's stderr only
        games.prepare(named(sc) if isinstance(opts.scenario, str) else opts.scenario, pb)
    try:
        with _live_view(args.foxglove_live) as live:  # stopped on every way the run ends
            outcome = run(opts, on_open=None if live is None else live.attach)
        if live is not None:
            outcome.summary["live"] = live.report()
    except DriveSetupError as e:
        sys.stderr.write(f"ddr-pursuit run: drive setup failed: {e}\n")
        return 1
    plot = None if args.no_plot or outcome.result is None else (
        args.plot or (_default_plot() if opts.sil and opts.transport == "can" else None))
    # first: nothing optional may lose it; never a plot path that will not be written (the hint follows)
    print_summary(outcome.summary, args.json, plot if plot and plotting_available() else None)
    if plot:
        status = write_plot(outcome.result, plot)
        if status:
            return status if outcome.status == 0 else outcome.status
    return outcome.status


def _live_view(live):
    """The context of ``--foxglove-live``: the started live view (its address said on stderr), or None.
    LiveViewError (exit 2, naming the address) when it cannot listen."""
    import contextlib
    if live is None:
        return contextlib.nullcontext()
    from ddr_pursuit.runtime.live_view import LiveView
    view = LiveView(live).open()
    sys.stderr.write(f"ddr-pursuit run: live view on {view.url} (Foxglove: Open connection, Foxglove WebSocket)\n")
    sys.stderr.flush()
    return view


def _logging(level: str):
    """stdlib logging on stderr, one line a record without a timestamp (journald stamps it under systemd)."""
    import logging
    logging.basicConfig(level=getattr(logging, level.upper()), format="%(levelname)s %(name)s: %(message)s",
                        stream=sys.stderr)
    return logging.getLogger("ddr_pursuit")
