"""Read and check a robot description file (TOML, standard library ``tomllib``) against :data:`SCHEMA`.

:func:`load` returns a :class:`RobotFile`: every key's value (the file's or the
default), and what follows from them -- the game's parameters (Vp from the
motor speed limit, b from the track width), the wheel mapping (gear ratio and
direction per wheel) and the scenario a run plays. Every rule that spans keys
(Ve < Vp, l >= b, a band inside itself, two different node ids in the drive's
range) is checked here, at configure time, with the key, the value and the rule
in the message of a :class:`RobotFileError`.
"""
from __future__ import annotations

import math
import sys
import tomllib
from dataclasses import replace

from ddr_pursuit.runtime.options import WheelMap

from .schema import IMPERFECTIONS, SCHEMA, SECTIONS, RobotFileError, check_value, key, show, suggest

__all__ = ["RobotFile", "load", "loads", "IMPERFECTIONS"]

#: what the capture law does with an undeclared imperfection ({} : its UNDECLARED default)
_CAPTURE_UNDECLARED = {
    "delay": "the capture law measures the observation's age on line (starts from {:g} s)",
    "noise": "the capture law measures the target noise from its filter's residuals (starts from {:g} m)",
    "accel_max": "the capture law assumes a conservative {:g} rad/s^2",
    "tau": "the capture law measures the wheels' lag in the observation's age (starts from {:g} s)",
}


class RobotFile:
    """The checked values of one robot file (``values``: ``"section.name" -> value``) and what follows.

    Build it with :func:`load` / :func:`loads`; ``source`` names the file in messages.
    """

    def __init__(self, values: dict, source: str = "<robot file>", given=(), sections=()) -> None:
        self.values, self.source, self.given = dict(values), source, frozenset(given)
        self.sections = frozenset(sections) | {p.split(".")[0] for p in self.given}  # the [tables] the file has
        self._check_cross()

    def __getitem__(self, path: str):
        return self.values[path]

    # -- derived ---------------------------------------------------------------------------------------------
    @property
    def vp(self) -> float:
        """Top speed Vp = max_motor_speed x wheel_radius / gear_ratio [m/s]."""
        v = self.values
        return v["robot.max_motor_speed"] * v["robot.wheel_radius"] / v["robot.gear_ratio"]

    @property
    def b(self) -> float:
        """Half track [m] (the thesis's b)."""
        return 0.5 * self.values["robot.track_width"]

    @property
    def wheel_map(self) -> WheelMap:
        v = self.values
        return WheelMap(v["robot.gear_ratio"], v["robot.direction_left"], v["robot.direction_right"])

    @property
    def nodes(self) -> tuple[int, int] | None:
        """(left, right) node ids, or None for the drive profile's default."""
        left, right = self.values["can.node_left"], self.values["can.node_right"]
        return None if left < 0 and right < 0 else (left, right)

    def params(self):
        """The game's parameters (:mod:`controller.params`) with this robot's wheel radius."""
        return self.scenario().params

    def scenario(self):
        """The :class:`runtime.scenario.Scenario` a run of this file plays (the robot at the origin heading +x)."""
        from ddr_pursuit.runtime import games as scenarios  # the free-form starts
        v = self.values
        common = dict(vp=self.vp, ve=v["game.evader_speed"], b=self.b, evader=v["target.evader"],
                      duration=v["game.seconds"])
        mode = v["game.mode"]
        if mode == "capture":
            # reduced frame (thesis eq. 6.2): x to the robot's right, y ahead
            sc = scenarios.custom("capture", l=v["game.capture_radius"], x=-v["target.start_left"],
                                  y=v["target.start_ahead"], **common)
        elif mode == "track":
            sc = scenarios.custom("track", L=v["game.track_distance"], **common)
        else:
            sc = scenarios.custom("band", L=v["game.track_distance"], L_min=v["game.band_min"],
                                  L_max=v["game.band_max"], goal_L=v["game.band_goal"], eps=v["game.band_tolerance"],
                                  **common)
        # the robot starts at the origin of its odometry frame, heading +x (where udp x/y targets are given)
        xp, yp, th = sc.pursuer_pose
        dx, dy = sc.evader_xy[0] - xp, sc.evader_xy[1] - yp
        evader = (dx * math.cos(th) + dy * math.sin(th), -dx * math.sin(th) + dy * math.cos(th))
        sc = sc.with_(name=f"robot-file:{self.source}", title=f"robot file {self.source}",
                      params=replace(sc.params, r=v["robot.wheel_radius"]), pursuer_pose=(0.0, 0.0, 0.0),
                      evader_xy=evader)
        told = {name: value for name, value in self.imperfections().items() if value is not None}
        if mode == "track":
            # a real robot is judged at the tolerance the configure-time check holds it to (the thesis's
            # scenarios keep their 5 %): a start the check accepted is never called lost by a tighter one
            from ddr_pursuit.controller.track_check import REAL_WHEEL_TOL
            sc = sc.with_(track_tol=REAL_WHEEL_TOL)
            return sc.with_(pursuer_options=self._track_options(told)) if told else sc
        if mode != "capture":
            return sc
        # the robust capture law is told what the file declares; a key it leaves out is undeclared
        # (absent from capture_options: the law measures it and assumes its conservative default)
        opts: dict = {"capture_options": told}
        if v["game.table_resolution"] > 0:
            opts["table_resolution"] = v["game.table_resolution"]
        return sc.with_(pursuer_options=opts)

    def imperfections(self) -> dict:
        """The law's name (:data:`IMPERFECTIONS`) -> the declared value ([s], [m], [rad/s^2], [s]), or None
        where the file leaves the key out: undeclared, which is not the same as a declared 0 (ideal)."""
        return {name: (self.values[path] if path in self.given else None) for path, name in IMPERFECTIONS.items()}

    def undeclared(self) -> dict:
        """``section.name`` -> what the run does about each imperfection key the file leaves out (for
        ``config check``): the capture law measures it or assumes a conservative default; the track game's
        real-wheel check counts a delay, lag or noise left out as 0 and plays a missing acceleration bound
        at the conservative default (:meth:`_track_undeclared`)."""
        from ddr_pursuit.controller.capture.robust import UNDECLARED, default_capture_policy
        mode = self.values["game.mode"]
        exact = mode == "capture" and default_capture_policy(self.params()) == "exact"
        out = {}
        for path, name in IMPERFECTIONS.items():
            if path in self.given:
                continue
            if exact:  # Ve/Vp beyond where the robust law is verified: the thesis's exact law plays
                out[path] = "not used: the capture game plays the exact law at this Ve/Vp (it measures nothing)"
            elif mode == "capture":
                out[path] = _CAPTURE_UNDECLARED[name].format(UNDECLARED[name])
            elif mode == "track":
                out[path] = self._track_undeclared(name)
            else:
                out[path] = "not used by the band game"
        return out

    def _track_undeclared(self, name: str) -> str:
        """What the track game's real-wheel check says about imperfection ``name`` the file leaves out.

        A delay, lag or noise left out counts as 0 (what the check cannot see it cannot refuse); the
        acceleration bound is played at the capture law's conservative default (``UNDECLARED``, 6 rad/s^2):
        if the start is lost there, the line says so and which bound [rad/s^2] the start needs.
        """
        from ddr_pursuit.controller.capture.robust import UNDECLARED
        if name != "accel_max":
            return "not counted by the track game's real-wheel check: counted as 0 (declare it to be refused in time)"
        a0 = UNDECLARED["accel_max"]
        why = self._track_refusal(a0)
        if not why:
            return (f"the track game's real-wheel check holds this start even at the conservative {a0:g} rad/s^2 "
                    f"(the capture law's default)")
        need = self._track_accel_needed(a0)
        fix = (f"declare it: the check holds this start from about {need:.3g} rad/s^2" if need is not None else
               "no acceleration bound holds it (the declared values alone lose it)")
        return (f"WARNING: at the conservative {a0:g} rad/s^2 (the capture law's default) the track game's check "
                f"would refuse this start ({why.removeprefix('track: ')}); {fix}")

    def _track_refusal(self, accel_max: float) -> str:
        """The track game's refusal [-] of this file's start with ``accel_max`` [rad/s^2] added, or ``""``."""
        from ddr_pursuit.runtime.games import spec
        told = {n: v for n, v in self.imperfections().items() if v is not None}
        told["accel_max"] = accel_max
        sc = self.scenario()
        track = spec("track")
        try:
            track.controller_kwargs(sc, track.games(sc), 0, self._track_options(told))
        except ValueError as e:
            return str(e)
        return ""

    def _track_accel_needed(self, lo: float, hi: float = 1e4) -> float | None:
        """The least acceleration bound [rad/s^2] in ``(lo, hi]`` the track check accepts, to 10 %
        (bisection in log space: the check holds more with faster wheels), or None if not even ``hi``."""
        if self._track_refusal(hi):
            return None
        while hi > 1.1 * lo:
            mid = math.sqrt(lo * hi)
            if self._track_refusal(mid):
                lo = mid
            else:
                hi = mid
        return hi

    def _track_options(self, told: dict) -> dict:
        """The track game's pursuer options: the declared imperfections for its real-wheel refusal
        (``robot``) and, for a noisy target, the loop's estimator with the steady-state (Kalata) gains for
        that noise at the control rate (100 Hz when the file leaves it to the transport)."""
        opts: dict = {"robot": dict(told)}
        if told.get("noise", 0.0) > 0.0:
            from ddr_pursuit.controller.capture.robust import kalata_gains
            a, b = kalata_gains(told["noise"], 1.0 / (self.values["game.rate"] or 100.0))
            opts["estimator"] = {"estimator_alpha": a, "estimator_beta": b}
        return opts

    def winnable(self) -> tuple[bool, str]:
        """Whether the game is won for the assumed Ve, and why (the thesis's criterion in words)."""
        p = self.params()
        mode = self.values["game.mode"]
        if mode == "capture":
            from ddr_pursuit.controller.capture.primary import barrier_splits
            if barrier_splits(p):
                return False, (f"the barrier closes on the y-axis (tan S = {math.tan(p.S):.4f} <= rho_v rho_d = "
                               f"{p.rho_v * p.rho_d:.4f}, thesis Theorem 6.19): the target escapes from starts "
                               f"behind it")
            return True, (f"the barrier does not close (tan S = {math.tan(p.S):.4f} > rho_v rho_d = "
                          f"{p.rho_v * p.rho_d:.4f}, thesis Theorem 6.19): capture from every start")
        from ddr_pursuit.controller.track import TrackingGame
        best = TrackingGame(p if mode == "track" else _track_of(p)).best_ratio()
        rho = p.ve_max / p.vp_max
        ok = rho <= best
        at = "L" if mode == "track" else "L = band_min"
        return ok, (f"Ve/Vp = {rho:.4f} {'<=' if ok else '>'} 1/sqrt(1 + (b/L)^2) = {best:.4f} at {at} (thesis "
                    f"Remark 3.11, the best start: aligned): {'held from aligned starts' if ok else 'lost from every start'}")

    def derived(self) -> dict:
        """What ``config check`` prints: the robot and the game that follow from the file."""
        v, p = self.values, self.params()
        out = {"vp_m_s": self.vp, "ve_m_s": v["game.evader_speed"], "half_track_b_m": self.b,
               "wheel_radius_m": v["robot.wheel_radius"], "gear_ratio": v["robot.gear_ratio"],
               "max_wheel_rate_rad_s": self.vp / v["robot.wheel_radius"],
               "turn_rate_max_rad_s": self.vp / self.b, "directions": [v["robot.direction_left"],
                                                                       v["robot.direction_right"]],
               "game": v["game.mode"], "rho_v": p.ve_max / p.vp_max}
        if v["game.mode"] == "capture":
            out.update(capture_radius_m=p.l, y_c_m=p.y_c, S_deg=math.degrees(p.S))
        ok, why = self.winnable()
        own = v["output.transport"] not in ("can", "plant")  # mavlink and ros2 bring their own target
        out.update(winnable=ok, why=why, transport=v["output.transport"],
                   target=f"the {v['output.transport']} transport" if own else v["target.source"])
        return out

    # -- the rules that span keys -------------------------------------------------------------------------------
    def _check_cross(self) -> None:
        v = self.values
        if not v["game.evader_speed"] < self.vp:
            raise RobotFileError(f"game.evader_speed = {v['game.evader_speed']!r}: must be < the robot's Vp = "
                                 f"robot.max_motor_speed x robot.wheel_radius / robot.gear_ratio = {self.vp:.6g} m/s")
        b = self.b
        rules = {"capture": [("game.capture_radius", b, "half of robot.track_width")],
                 "band": [("game.band_min", b, "half of robot.track_width"),
                          ("game.band_max", v["game.band_min"], "game.band_min")],
                 "track": []}[v["game.mode"]]
        for path, lo, what in rules:
            if not v[path] >= lo:
                raise RobotFileError(f"{path} = {v[path]!r}: must be >= {what} = {lo:.6g} m")
        if v["game.mode"] == "band" and not v["game.band_min"] <= v["game.band_goal"] <= v["game.band_max"]:
            raise RobotFileError(f"game.band_goal = {v['game.band_goal']!r}: must be in [game.band_min, "
                                 f"game.band_max] = [{v['game.band_min']:g}, {v['game.band_max']:g}] m")
        self._check_nodes()
        self._check_target()
        self._check_continuous()
        self._check_imperfections()
        try:
            sc = self.scenario()
        except ValueError as e:  # a start on the capture circle, a game's own rule
            raise RobotFileError(f"{self.source}: {e}") from None
        self._check_track_wheels(sc)
        self._check_table()
        self._check_outputs()

    def _check_track_wheels(self, sc) -> None:
        """The track game refuses, at configure time, a start whose speed margin the declared imperfections
        eat (controller.track_check.real_wheel_refusal): the run's own controller build, so the same reason."""
        told = (sc.pursuer_options or {}).get("robot")
        if sc.game != "track" or not told:
            return
        from ddr_pursuit.runtime.games import spec
        track = spec("track")
        try:
            track.controller_kwargs(sc, track.games(sc), 0, sc.pursuer_options)
        except ValueError as e:
            keys = ", ".join(f"{p} = {self.values[p]!r}" for p in IMPERFECTIONS if p in self.given)
            raise RobotFileError(f"{keys}: {e}") from None

    def _check_outputs(self) -> None:
        """The files a run writes: named by their kind (the folder is checked when the run starts)."""
        for path, suffix in (("log.plot", ".png"), ("log.record", ".mcap")):
            name = self.values[path]
            if name and not name.lower().endswith(suffix):
                raise RobotFileError(f"{path} = {name!r}: must be empty (none) or name a {suffix} file")

    def _check_table(self) -> None:
        """game.table_resolution against the table the capture game builds at start-up: it must fit the
        table's most cells per side (a run failed later naming no key)."""
        v = self.values
        res = v["game.table_resolution"]
        if v["game.mode"] != "capture":
            return
        from ddr_pursuit.controller.capture.table import N_MAX, pick_resolution, region1_radius
        half = 1.1 * region1_radius(self.params())  # the table's default extent (CapturePolicyTable.build)
        if res == 0:
            try:  # the default cell: region I may be too large for any table (a target far slower than Vp)
                pick_resolution(self.params(), half, None)
            except ValueError as e:
                from .plausible import warnings
                likely = next((w for w in warnings(self) if w.startswith("robot.")), None)  # a unit mistake?
                raise RobotFileError(f"game.evader_speed = {v['game.evader_speed']!r} with Vp = {self.vp:.6g} m/s: "
                                     f"{e}" + (f"; is the robot right? {likely}" if likely else "")) from None
            return
        if not res <= half:
            raise RobotFileError(f"game.table_resolution = {res!r}: must be <= the table's half width "
                                 f"{half:.6g} m (1.1 x the radius of region I)")
        if math.ceil(half / res) > N_MAX:
            raise RobotFileError(f"game.table_resolution = {res!r}: {math.ceil(half / res)} cells per side, more "
                                 f"than the table holds ({N_MAX}); use at least {half / N_MAX:.6g} m, or 0")

    def _check_nodes(self) -> None:
        from ddr_pursuit.bridge.can.drive import drive_class
        left, right = self.values["can.node_left"], self.values["can.node_right"]
        if (left < 0) != (right < 0):
            raise RobotFileError(f"can.node_left = {left}, can.node_right = {right}: give both or neither (-1)")
        if left >= 0:
            try:
                drive_class(self.values["can.drive"]).check_nodes((left, right))
            except ValueError as e:
                raise RobotFileError(f"can.node_left, can.node_right = {left}, {right}: {e}") from None

    def _check_continuous(self) -> None:
        v = self.values
        if v["game.on_capture"] == "end":
            return
        if v["game.mode"] != "capture":
            raise RobotFileError(f"game.on_capture = {v['game.on_capture']!r}: only the capture game ends in a "
                                 f"capture (game.mode = {v['game.mode']!r})")
        if not v["game.rearm_distance"] > v["game.capture_radius"]:
            raise RobotFileError(f"game.rearm_distance = {v['game.rearm_distance']!r}: must be > "
                                 f"game.capture_radius = {v['game.capture_radius']!r} m")

    def _check_target_mavlink(self) -> None:
        from ddr_pursuit.bridge.mavlink.link import check_url
        v = self.values
        try:
            check_url(v["target.mavlink_url"])
        except ValueError:
            raise RobotFileError(f"target.mavlink_url = {v['target.mavlink_url']!r}: must be udpin:HOST:PORT, "
                                 f"udpout:HOST:PORT, udp:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or a serial "
                                 f"device /dev/ttyX[,BAUD]") from None
        if v["target.origin_sysid"] == v["target.mavlink_sysid"]:
            raise RobotFileError(f"target.origin_sysid = {v['target.origin_sysid']}: must differ from "
                                 f"target.mavlink_sysid")

    def _check_target(self) -> None:
        v = self.values
        if v["target.source"] != "sim" and v["output.transport"] not in ("can", "plant"):
            raise RobotFileError(f"target.source = {v['target.source']!r}: only with output.transport 'can' or "
                                 f"'plant' (the {v['output.transport']!r} transport brings its own target)")
        if v["target.source"] == "mavlink":
            self._check_target_mavlink()
        # target.evader: its choices are the evader registry's (schema), checked with the key itself; the
        # games it can play, declared by the strategy (its ``games``), here
        if v["target.evader"]:
            from ddr_pursuit.runtime.scenario import EVADERS
            games = getattr(EVADERS[v["target.evader"]], "games", None)
            if games is not None and v["game.mode"] not in games:
                raise RobotFileError(f"target.evader = {v['target.evader']!r}: plays the {' or '.join(games)} "
                                     f"game, not game.mode = {v['game.mode']!r}")

    def _check_imperfections(self) -> None:
        """The capture game hands the robot's imperfections to its robust pursuer, whose bounds are narrower
        than the keys' own (a run failed later with the law's message, naming no key)."""
        v = self.values
        if v["game.mode"] != "capture":
            return
        from ddr_pursuit.controller.capture.robust import RobotImperfections
        for path, name in (("robot.sensing_delay", "delay"), ("robot.max_wheel_accel", "accel_max"),
                           ("robot.motor_lag", "tau"), ("robot.sensing_noise", "noise")):
            try:
                RobotImperfections(**{name: v[path]})
            except ValueError as e:
                raise RobotFileError(f"{path} = {v[path]!r}: beyond what the capture game's robust pursuer "
                                     f"plans for ({e})") from None


def _track_of(p):
    from ddr_pursuit.controller.params import TrackParams
    return TrackParams(p.vp_max, p.ve_max, p.b, p.L_min)


def loads(text: str, source: str = "<robot file>") -> RobotFile:
    """Check TOML ``text``; RobotFileError (a ValueError) for a syntax error, an unknown key or a broken rule."""
    doc = _parse(text, source)
    values = {k.path: k.default for k in SCHEMA}
    given = []
    for section, table in doc.items():
        if section not in SECTIONS:
            raise RobotFileError(f"[{section}]: unknown section" + suggest(section, SECTIONS))
        if not isinstance(table, dict):
            raise RobotFileError(f"{section} = {show(table)}: must be a [{section}] table")
        names = [k.name for k in SCHEMA if k.section == section]
        for name, value in table.items():
            if name not in names:
                raise RobotFileError(f"{section}.{name}: unknown key" + suggest(name, names))
            k = key(f"{section}.{name}")
            values[k.path] = check_value(k, value)
            given.append(k.path)
    return RobotFile(values, source, given, doc)


def _parse(text: str, source: str) -> dict:
    """The TOML document of ``text``; RobotFileError for anything tomllib refuses or cannot finish."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise RobotFileError(f"{source}: not valid TOML: {e}") from None
    except RecursionError:  # tomllib descends once per nesting level of an array or inline table
        raise RobotFileError(f"{source}: not valid here: arrays or inline tables nested too deep (no key of a "
                             f"robot file holds even one level)") from None
    except ValueError:  # tomllib lets int() refuse an integer of more than 4300 digits
        raise RobotFileError(f"{source}: not valid here: an integer of more than "
                             f"{sys.get_int_max_str_digits()} digits") from None


def load(path: str) -> RobotFile:
    """Read and check the robot file at ``path`` (OSError if it cannot be read)."""
    with open(path, "rb") as f:
        data = f.read()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise RobotFileError(f"{path}: not UTF-8 text") from None
    return loads(text, source=path)
