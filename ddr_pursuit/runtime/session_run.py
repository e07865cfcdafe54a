"""One run, whatever the transport: scenario -> controller -> transport -> session -> summary.

Exit status of a run (:attr:`RunOutcome.status`, also ``ddr-pursuit run``'s):
0 the run ended normally (decided or the time limit), 1 it halted (a drive
fault, bus errors, a dead simulated autopilot, no connection, an exception),
128 + N when signal N ended it (130 SIGINT, 143 SIGTERM, 129 SIGHUP); the
stop was on the wire before any of them.
"""
from __future__ import annotations

import logging
import math
import signal
from array import array
from dataclasses import dataclass
from typing import Any

from ddr_pursuit.controller.errors import ParameterError
from ddr_pursuit.controller.session import EXIT_FAILED, Session, Terminated, TransportError, exit_status, signals_raise

from . import transport_module
from .games import build_controller, games_for, predict, spec
from .options import RunOptions
from .outcome import summarize
from .record import Recorder, SimResult
from .scenario import named

__all__ = ["RunOutcome", "run_session", "MAX_RATE_HZ", "MAX_SECONDS"]

_log = logging.getLogger("ddr_pursuit.run")

#: round trips a synced clock's offset needs before its ages count towards the told one [-]: one bounds the
#: offset to its own width, and one read late (a busy receiver: a lockstep SIL run on a loaded machine read
#: 5 ms off) moves the midpoint; the intersection of a few is as narrow as the fastest (TIMESYNC's fast
#: requests: about 0.6 s)
MIN_SYNCS = 3

#: highest control rate a run accepts [Hz]
MAX_RATE_HZ = 2000.0
#: longest run [s] (the record is preallocated: 9 floats per tick)
MAX_SECONDS = 86_400.0
#: most ticks one run may record
MAX_TICKS = 2_000_000


@dataclass
class RunOutcome:
    """``summary`` (the JSON), ``result`` (:class:`ddr_pursuit.runtime.record.SimResult`, None without a run), ``status``."""

    summary: dict
    result: SimResult | None
    status: int


def _scenario(opts: RunOptions):
    sc = named(opts.scenario) if isinstance(opts.scenario, str) else opts.scenario
    if opts.evader is not None:
        sc = sc.with_(evader=opts.evader, evader_options={})
    return sc


def check_run(rate_hz: float, seconds: float, *, recorded: bool = True) -> None:
    """Bounds of a run: rate [Hz], length [s] and the ticks they make (``recorded``: every tick is kept);
    ParameterError naming the bound."""
    if not (math.isfinite(rate_hz) and 1.0 <= rate_hz <= MAX_RATE_HZ):
        raise ParameterError(f"rate={rate_hz!r}: must be in [1, {MAX_RATE_HZ:g}] Hz")
    if not (math.isfinite(seconds) and 0.0 < seconds <= MAX_SECONDS):
        raise ParameterError(f"seconds={seconds!r}: must be in (0, {MAX_SECONDS:g}] s")
    if recorded and seconds * rate_hz > MAX_TICKS:
        raise ParameterError(f"seconds x rate = {seconds * rate_hz:g} ticks: at most {MAX_TICKS} (the record is "
                             f"preallocated)")


class _Observer:
    """The session's ``observe``: the run tap (record, status line) and one recorder row per game tick,
    pursuer mode changes as events."""

    def __init__(self, recorder: Recorder, controller, transport, tap) -> None:
        self.rec, self.status, self.transport, self.tap = recorder, controller.status, transport, tap
        self._captured = False
        self.teller: _AgeTeller | None = None  # set once the transport is open; None again once it has told

    def __call__(self, t: float, now_ns: int) -> bool:
        teller = self.teller
        if teller is not None and teller(t):
            self.teller = None
        st = self.status
        truth = self.transport.truth()
        sent = self.transport.sent()
        left, right = st.command if sent is None else sent
        self.tap.put(t, now_ns, left, right, truth)
        if truth is None:
            if not st.has_inputs:
                return not self.rec.full
            truth = st.pursuer + st.evader
        rec = self.rec
        xp, yp, thp, xe, ye = truth
        go_on = rec.add(t, xp, yp, thp, xe, ye, left, right, st.time_to_capture,
                        fresh=st.reason not in ("stale", "no_input"))  # decided only on a fresh observation
        if rec.capture_time is not None and not self._captured:
            self._captured = True
            self.tap.capture(rec.capture_time, float(rec.rows[rec.n - 1, 8]))
        rec.label(round(t, 6), "pursuer", st.region)
        return go_on


def _open_default(transport, controller, scenario, games) -> None:
    """The ``open`` hook of a transport module that defines none: ``transport.open(controller)``."""
    transport.open(controller)


def _at_rate(scenario, rate_hz: float) -> dict | None:
    """The scenario's pursuer options with the robust capture law told the loop period 1/``rate_hz`` [s]
    (its gains are sized from it); other games and the exact law as they are."""
    popts = dict(scenario.pursuer_options or {})
    if scenario.game != "capture":
        return popts or None
    co = dict(popts.get("capture_options") or {})
    if co.get("policy", "robust") == "robust" and "period" not in co:
        co["period"] = min(0.1, 1.0 / rate_hz)
    popts["capture_options"] = co
    return popts


def run_session(opts: RunOptions, *, on_open=None) -> RunOutcome:
    """Play ``opts.scenario`` over ``opts.transport``; see the module doc for the status.

    ``on_open(transport, session)`` is called once everything is open, before the
    first tick (tests inject faults or signals there).
    """
    scenario = _scenario(opts)
    mod = transport_module(opts.transport)
    rate = float(opts.rate_hz if opts.rate_hz is not None else mod.default_rate(opts))
    seconds = float(scenario.duration if opts.seconds is None else opts.seconds)
    check_run(rate, seconds, recorded=opts.on_capture == "end")
    games = games_for(scenario)
    controller = build_controller(scenario, games, seed=opts.seed, options=_at_rate(scenario, rate),
                                  **_controller_overrides(opts))
    period_ns = int(round(1e9 / rate))
    tap, transport = _tap_and_transport(opts, mod, scenario, games, controller, seconds, rate)
    recorder, session = _session(opts, mod, scenario, controller, transport, tap, seconds, rate, period_ns)
    looped = session.transport
    try:
        with signals_raise():  # a signal while connecting still reaps what open() started
            getattr(mod, "open", _open_default)(transport, controller, scenario, games)
    except (TransportError, Terminated) as e:
        transport.stop(0)
        transport.close()
        status = exit_status(e.signum) if isinstance(e, Terminated) else EXIT_FAILED
        why = f"signal {signal.Signals(e.signum).name} while connecting" if isinstance(e, Terminated) else str(e)
        tap.close(end=f"not ready: {why}", status=status)
        summary = {"error": why, "transport": opts.transport, "scenario": scenario.name, "exit_status": status}
        summary.update(transport.report(0.0))
        return RunOutcome(summary, None, status)
    except BaseException as e:
        transport.stop(0)
        transport.close()
        tap.close(end=f"exception {type(e).__name__}: {e}", status=EXIT_FAILED)
        raise
    age_told = _age_teller(controller, transport, scenario, session.observe)
    if on_open is not None:
        on_open(transport, session)
    res = session.run()  # owns stop, deactivate, close and the record's close on every path
    if res.status != 0:
        recorder.end("interrupted" if res.signal is not None else "halted")
    # a target from outside the process is not the scenario's evader: its forecast means nothing there
    predicted = _predict(scenario, games) if opts.target.source == "sim" else (None, None)
    result = recorder.result(dt=period_ns * 1e-9, seed=opts.seed, predicted=predicted)
    played = getattr(controller, "params", None)  # a vehicle fit at connect may have changed the game
    if isinstance(played, type(scenario.params)) and played != scenario.params:
        result.scenario = scenario.with_(params=played)  # the run's plot draws the game played, not the file's
    # the region history re-classifies a sampled state every 0.25 s: skipped for long runs
    summary = summarize(result, games=games if res.run_s < 120 else None)
    loop_s = res.ticks * period_ns * 1e-9  # the time the loop ran for (simulated in lockstep)
    summary.update(looped.report(loop_s))
    summary.update({
        "clock": "lockstep" if opts.lockstep else "wall",
        "rate_hz": rate,
        "ticks": res.ticks,
        "overruns": res.overruns,
        "end": res.end,
        "exit_status": res.status,
        "controller": controller.counters(),
        "wall_time_s": round(res.wall_s, 3),
        "age_told": _age_final(age_told),
    })
    if opts.record:
        summary["record"] = tap.report()
    return RunOutcome(summary, result, res.status)


class _AgeTeller:
    """Hands the capture law, once, the measured age of what its observations' stamps do not carry
    (``PursuitController.tell_robot(delay=...)``, the robot file's silence on ``delay`` assumed), from inside
    the loop: after :data:`ddr_pursuit.runtime.bringup.ages.MIN_SAMPLES` honest samples (a shared clock, or
    one synced by :data:`MIN_SYNCS` round trips: a lockstep SIL syncs only once its simulated clock runs),
    their median (:func:`delay_to_tell`).

    Which age: the law predicts the evader across ``delay`` plus the age of its box's stamp, and its own pose
    across ``delay`` plus the time since the tick that first saw it, never the pose's stamp. So the pose's
    age is what the law cannot see however honest its stamps are (MAVLink time_boot_ms through TIMESYNC, ROS 2
    odometry headers), and it is what is told. The evader's age is never told again: where its stamps are
    honest its box already holds its capture time (the UDP target's ``t``, ROS 2 target headers; told, it
    would count twice), and where they are not (a MAVLink target: another vehicle's clock) it is not known.
    The one ``delay`` then predicts an evader whose stamps are honest by the pose's age further than needed
    (the same the law's own heading identification settles on when nothing is declared), and a MAVLink
    evader, arrival-stamped, by the pose's age (the link's part of its own age).

    Called by the observer every tick until it returns True (told, or refused): until then it reads the
    estimator's counters only (no container is built); the telling itself allocates, once. ``result`` is the
    summary's ``age_told``."""

    __slots__ = ("controller", "owner", "attr", "_est", "_n", "_k", "_ages", "result")

    def __init__(self, controller, owner, attr: str, result: dict) -> None:
        from .bringup.ages import MIN_SAMPLES
        self.controller, self.owner, self.attr, self.result = controller, owner, attr, result
        self._ages = array("q", [0] * MIN_SAMPLES)
        self._est: Any = None  # the ClockOffset read last
        self._n = self._k = 0

    def __call__(self, t: float) -> bool:
        est = getattr(self.owner, self.attr, None)  # read each time: a restart of our clock replaces it
        if est is not self._est:
            self._est, self._k = est, 0
            self._n = est.n if est is not None else 0
            return False
        if est is None or est.n == self._n:
            return False
        self._n = est.n
        if est.mode == "free" or (est.mode == "synced" and est.syncs < MIN_SYNCS):
            self._k = 0  # not honest (yet): only a shared clock's samples or a well synced one's count
            return False
        ages, k = self._ages, self._k
        ages[k] = est.age_ns + est.offset_ns  # arrival - stamp: told against the offset known then
        k += 1
        self._k = k
        if k < len(ages):
            return False
        self._tell(t)
        return True

    def summary(self) -> dict:
        """What :func:`delay_to_tell` reads: the honest samples' median age [s] (against the newest offset: a
        round trip measured since then is as good or better) and their count."""
        est, d = self._est, sorted(self._ages[:self._k])
        return {"mode": est.mode, "n": len(d), "clock_mismatch": est.summary()["clock_mismatch"],
                "median_s": (d[len(d) // 2] - est.offset_ns) * 1e-9 if d else None}

    def _tell(self, t: float) -> None:
        from ddr_pursuit.controller.errors import DDRPursuitError

        from .bringup.ages import delay_to_tell
        r = self.result
        seen = self.summary()
        r.update(at_s=round(t, 3), samples=seen["n"], median_s=seen["median_s"])
        value = delay_to_tell(self)
        if value is None:
            r["why"] = "not told: the source's clock does not match ours (clock_mismatch)"
            _log.warning("measured age of %s: %s", r["source"], r["why"])
            return
        try:
            modes = self.controller.tell_robot(delay=value)
        except DDRPursuitError as e:  # the run goes on with what the law measures itself
            r["why"] = f"not told: {e}"
            _log.warning("measured age of %s: %s", r["source"], r["why"])
            return
        r.update(delay_s=round(value, 4), modes=list(modes), why="measured")
        _log.info("measured age of %s: %.0f ms (median of %d samples at %.2f s): told the capture law (%s)",
                  r["source"], value * 1e3, seen["n"], t, ", ".join(modes))


def _age_teller(controller, transport, scenario, observe) -> dict:
    """Set up the hand-over of the pose's measured age (:class:`_AgeTeller`) on ``observe`` (the session's
    observer, or the continuous run's wrapper of it); returns the summary's ``age_told`` (filled in when it
    tells): ``delay_s`` [s] told (None: not told), ``source``, ``why``."""
    declared = ((scenario.pursuer_options or {}).get("capture_options") or {}).get("delay")
    out: dict = {"delay_s": None, "source": None, "why": ""}
    if declared is not None:  # a declared value wins over a measured one
        out.update(why=f"declared: delay = {declared:g} s in the robot file wins over the measured age")
        _log.info("measured age: not told, %s", out["why"][len("declared: "):])
        return out
    if not any(p is not None and hasattr(p, "tell") for p in getattr(controller, "policies", ())):
        out["why"] = "no policy of this game takes a delay"
        return out
    bridge_inputs = getattr(getattr(transport, "bridge", None), "inputs", None)
    if bridge_inputs is not None and hasattr(bridge_inputs, "pose_ages"):
        owner, attr = bridge_inputs, "pose_ages"  # MAVLink: the rover's time_boot_ms through TIMESYNC
    elif hasattr(getattr(transport, "source", None), "odometry_ages"):
        owner, attr = transport.source, "odometry_ages"  # ROS 2: the odometry's header stamps
    else:  # CAN feedback carries no stamp; the plant's pose is now
        out["why"] = "no stamped pose: the pose's age is not measurable here (the target's stamps carry its own)"
        return out
    out.update(source=getattr(getattr(owner, attr), "name", attr), why="waiting for honest stamps")
    obs = getattr(observe, "inner", observe)
    if isinstance(obs, _Observer):
        obs.teller = _AgeTeller(controller, owner, attr, out)
    return out


def _age_final(out: dict) -> dict:
    """``age_told`` at the end of the run: a teller still waiting says why it never told."""
    if out["delay_s"] is None and out["why"] == "waiting for honest stamps":
        from .bringup.ages import MIN_SAMPLES
        out["why"] = (f"not told: fewer than {MIN_SAMPLES} samples on a shared or synced clock (no TIMESYNC answer, "
                      "or no stamped sample)")
    return out


def _observe(opts: RunOptions, scenario, recorder, controller, transport, tap):
    """The session's ``observe`` and the transport it loops over: as they are, or for continuous operation
    (a capture does not end the run: hold station or wait for the next target)."""
    observe = _Observer(recorder, controller, transport, tap)
    if opts.on_capture == "end":
        return observe, transport
    from .continuous import AfterCapture, HoldingTransport
    after = AfterCapture(observe, controller.status, opts.on_capture, spec(scenario.game).capture_distance(scenario),
                         opts.rearm_distance_m, tap=tap)
    return after, HoldingTransport(transport, after)


def _recorder(opts: RunOptions, scenario, seconds: float, rate: float) -> Recorder:
    """The in-memory record of the summary and plot: one chase, or (continuous runs) every chase."""
    rows = min(int(seconds * rate), MAX_TICKS) + 2
    if opts.on_capture == "end":
        return Recorder(scenario, rows, ttc=True)
    from .continuous import ChaseRecorder
    return ChaseRecorder(scenario, rows, ttc=True)


def _session(opts: RunOptions, mod, scenario, controller, transport, tap, seconds: float, rate: float,
             period_ns: int):
    """The in-memory recorder and the session over ``transport`` (wrapped for continuous runs), whose
    shutdown closes the record; refused settings close the (never opened) transport and the record."""
    try:
        recorder = _recorder(opts, scenario, seconds, rate)
        observe, looped = _observe(opts, scenario, recorder, controller, transport, tap)
    except BaseException as e:
        try:
            transport.close()
        finally:
            tap.close(end=f"exception {type(e).__name__}: {e}", status=EXIT_FAILED)
        raise
    session = Session(controller, looped, period_ns=period_ns, max_ticks=int(seconds * rate) + 1,
                      ready_ticks=int(mod.ready_seconds(opts) * rate) + 2, lockstep=opts.lockstep,
                      observe=observe, t0_ns=period_ns)
    session.on_shutdown = tap.close  # every way the session ends closes and flushes the record
    session.run_tap = tap  # the record tap, for followers of the run (the live view reads its rings)
    return recorder, session


def _tap_and_transport(opts: RunOptions, mod, scenario, games, controller, seconds: float, rate: float):
    """The run tap, started (the record opened: ParameterError when it cannot be), then the transport
    (the record closed again if making it fails)."""
    tap = _tap(opts, scenario, controller, rate)
    try:
        tap.start()
    except OSError as e:
        raise ParameterError(f"record {opts.record!r}: cannot be written: {e.strerror or e}") from None
    try:
        transport = mod.make(opts, scenario, games, seconds, rate)
    except BaseException as e:
        tap.close(end=f"not ready: {type(e).__name__}: {e}", status=EXIT_FAILED)
        raise
    bus = getattr(transport, "bus", None)
    tap.bus = bus if hasattr(bus, "stats") else None  # the status line's load figure
    from .targets import input_status
    tap.inputs = input_status(transport)  # the status line's target refusals by reason (None: nothing to say)
    from .record_inputs import surfaces
    tap.surfaces = surfaces(transport)  # every input surface's refusals by reason: record and status line
    tap.game_fit = lambda: getattr(transport, "law_model", None)  # /ddr/game: what a connect changed (MAVLink)
    return tap, transport


def _tap(opts: RunOptions, scenario, controller, rate: float):
    """The run tap: the MCAP record of ``opts.record`` (if any) and the ~1 Hz status line."""
    from .record_mcap import RunTap
    capture_m = spec(scenario.game).capture_distance(scenario)  # -inf: a game without capture
    return RunTap(controller, path=opts.record, config=_record_config(opts, scenario, rate), lockstep=opts.lockstep,
                  capture_m=capture_m,
                  capacity=max(1024, min(65536, int(rate * 60))))


def _record_config(opts: RunOptions, scenario, rate: float) -> dict:
    """The record's ``/ddr/config`` message: options, scenario, robot file (path and text)."""
    from dataclasses import replace
    text = None
    if opts.robot_file:
        try:
            with open(opts.robot_file, encoding="utf-8") as f:
                text = f.read(1 << 20)
        except OSError:
            text = None
    from .record_format import package_version
    return {"version": package_version(), "transport": opts.transport, "scenario": scenario.name, "rate_hz": rate,
            "lockstep": opts.lockstep, "options": replace(opts, scenario=scenario),
            "robot_file": opts.robot_file, "robot_file_text": text}


def _controller_overrides(opts: RunOptions) -> dict:
    """A target from outside the process is stale after its own timeout [s] (not the sim's 0.25 s)."""
    return {"input_timeout_s": opts.target.timeout_s} if opts.target.source != "sim" else {}


def _predict(scenario, games):
    # the game's forecast is informative only: a run must not fail for it
    try:
        return predict(scenario, games)
    except ValueError:
        return None, None
