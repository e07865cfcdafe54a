"""``ddr-pursuit sim`` on a track start tells the track game the simulated robot (issue 21 item 4).

``--accel-max``, ``--tau``, ``--delay``, ``--noise`` reach the configure-time real-wheel check as the
track game's declared ``robot``: a start those wheels cannot hold is refused with the reason (exit 2),
and a start they hold is judged at the check's own tolerance, never at the ideal figures' tighter one.
"""
import json
from types import SimpleNamespace

from ddr_pursuit.runtime.cli import main


def _args(**kw):
    base = dict(delay=0.0, tau=0.0, accel_max=0.0, noise=0.0, dt=None)
    return SimpleNamespace(**{**base, **kw})


def test_slow_wheels_refuse_fig3_10_at_configure_time_with_the_reason(capsys):
    assert main(["sim", "fig3.10", "--accel-max", "4", "--json"]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""  # nothing played, no summary
    assert "acceleration bound 4 rad/s^2" in cap.err and "cannot be held within +-10 % of L" in cap.err


def test_a_start_the_wheels_hold_runs_and_is_judged_at_the_checks_tolerance(capsys):
    assert main(["sim", "fig3.8", "--accel-max", "4", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["outcome"] == "tracked"
    L = 1.0  # fig3.8's rod
    # measured 1.051 L: the ideal figures' 5 % would have called this accepted run lost
    assert 1.05 * L < s["max_distance"] <= 1.1 * L


def test_the_ideal_start_keeps_its_own_tolerance_and_declares_nothing():
    from ddr_pursuit.sim import scenarios
    from ddr_pursuit.sim.commands.sim import _track_options, _track_tolerance
    sc = scenarios.get("fig3.10")
    assert _track_tolerance(_args(), sc) is sc
    assert _track_options(_args(), sc) == {}
    assert _track_tolerance(_args(tau=0.05), sc).track_tol == 0.1


def test_every_flag_is_declared_and_a_noisy_target_gets_the_run_estimators_gains():
    from ddr_pursuit.controller.capture.robust import kalata_gains
    from ddr_pursuit.sim import scenarios
    from ddr_pursuit.sim.commands.sim import _track_options
    sc = scenarios.get("fig3.8")
    o = _track_options(_args(delay=0.02, tau=0.05, accel_max=10.0, noise=0.01), sc)
    assert o["robot"] == {"delay": 0.02, "tau": 0.05, "accel_max": 10.0, "noise": 0.01}
    a, b = kalata_gains(0.01, sc.dt)
    assert o["estimator"] == {"estimator_alpha": a, "estimator_beta": b}


def test_a_declared_lag_the_check_cannot_hold_is_refused_too(capsys):
    # fig3.10's thin margin (3.1 %): 0.3 s of motor lag loses it
    assert main(["sim", "fig3.10", "--tau", "0.3"]) == 2
    assert "lag 300 ms" in capsys.readouterr().err
