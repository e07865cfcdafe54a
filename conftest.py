"""Rigs shared by tests/ and hil_tests/: one ``ddr-pursuit run`` over a transport, with fault hooks."""
from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

# Hypothesis profiles. No profile has a deadline: a per-example time limit is a wall-clock assertion, and
# the suite runs on loaded, shared machines. "ci" (loaded when CI=true) is derandomised: every CI run tries
# the same examples, so a failure there is reproducible by anyone and never a new random draw; it prints
# the blob to replay a failure. "dev" (elsewhere) keeps drawing fresh examples, which is how new failures
# are found; the local example database replays them until fixed (then pin them with @example).
# HYPOTHESIS_PROFILE=ci runs the CI examples locally.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True, database=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE") or ("ci" if os.environ.get("CI") == "true" else "dev"))


def run_over(transport: str = "can", *, bus: str | None = None, drive: str = "odrive", clock: str = "sim",
             at_tick=None, drop_rate: float = 0.0, sync_timeout_s: float = 5.0, arm_timeout_s: float = 3.0,
             url: str = "udpin:127.0.0.1:0", allow_no_drive_stop: bool = False, **kw):
    """Run ``ddr_pursuit.runtime.run`` and return ``(summary, result)``.

    ``at_tick=(n, action)`` calls ``action(transport, session)`` once, before tick ``n``
    (faults, signals, Ctrl-C injected mid-run). ``kw`` are further RunOptions fields
    (``scenario``, ``seconds``, ``seed``, ``evader``, ``rate_hz``).
    """
    from ddr_pursuit.runtime import CanOptions, MavlinkOptions, RunOptions, run

    can = CanOptions(bus=bus or "virtual:rig", drive=drive, drop_rate=drop_rate, sync_timeout_s=sync_timeout_s,
                     arm_timeout_s=arm_timeout_s, allow_no_drive_stop=allow_no_drive_stop)
    opts = RunOptions(transport=transport, lockstep=clock == "sim", sil=kw.pop("sil", True), can=can,
                      mavlink=MavlinkOptions(url=url, connect_timeout_s=20.0), **kw)

    def on_open(tr, session):
        if at_tick is None:
            return
        n, action = at_tick
        tick, count = session.tick, [0]

        def wrapped(now_ns):
            count[0] += 1
            if count[0] == n:
                action(tr, session)
            tick(now_ns)
        session.tick = wrapped
        if not session.lockstep:  # the wall clock runs the three stages: hook the first
            receive = session.receive

            def stage():
                count[0] += 1
                if count[0] == n:
                    action(tr, session)
                receive()
            session.receive = stage
    out = run(opts, on_open=on_open)
    return out.summary, out.result


@pytest.fixture
def run_rig():
    """:func:`run_over` as a fixture."""
    return run_over


@pytest.fixture
def closing():
    """``closing(obj)`` returns ``obj`` and calls its ``close()`` after the test (last made, first closed)."""
    made = []

    def keep(obj):
        made.append(obj)
        return obj
    yield keep
    for obj in reversed(made):
        obj.close()
