"""The ending signals (ddr_pursuit.controller.signals): raised once, 128 + N on every path (issue 23, item 10)."""
import os
import signal

import pytest

from ddr_pursuit.controller.signals import Terminated, process_handlers, session_handlers
from ddr_pursuit.runtime.cli import main as cli


def _kill(sig=signal.SIGTERM):
    os.kill(os.getpid(), sig)


@pytest.mark.parametrize("first, second", [(signal.SIGTERM, signal.SIGTERM), (signal.SIGTERM, signal.SIGINT),
                                           (signal.SIGINT, signal.SIGTERM), (signal.SIGHUP, signal.SIGHUP)])
def test_a_session_raises_the_first_signal_only(first, second):
    restore = session_handlers()
    raised = []
    try:
        try:
            _kill(first)
        except (Terminated, KeyboardInterrupt) as e:
            raised.append(e)
            _kill(second)  # while the stop goes out: not raised again
    finally:
        restore()
    assert len(raised) == 1
    assert isinstance(raised[0], KeyboardInterrupt) if first == signal.SIGINT else raised[0].signum == first


def test_the_process_handler_raises_outside_a_session_and_restores():
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Terminated) as e:
        with process_handlers():
            _kill()
    assert e.value.signum == signal.SIGTERM and signal.getsignal(signal.SIGTERM) == before


def test_after_a_session_ended_by_a_signal_the_process_lets_a_second_one_go_by():
    with process_handlers():
        restore = session_handlers()
        try:
            with pytest.raises(Terminated):
                _kill()
        finally:
            restore()
        _kill()  # the summary is being written: the first signal's status stands, nothing is raised
        _kill(signal.SIGHUP)


def test_the_process_own_command_line_ignores_signals_once_its_status_is_decided():
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGHUP)
    try:
        with process_handlers(final=True):
            pass
        assert signal.getsignal(signal.SIGTERM) == signal.SIG_IGN == signal.getsignal(signal.SIGHUP)
    finally:
        signal.signal(signal.SIGTERM, before[0])
        signal.signal(signal.SIGHUP, before[1])


@pytest.mark.parametrize("sig, status", [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_a_signal_before_any_session_exits_128_plus_n(sig, status, monkeypatch, capsys):
    """The default action (exit -N) was all a signal got outside a session (a policy table being built)."""
    from ddr_pursuit.runtime.robotfile import render

    def markdown():
        _kill(sig)
        raise AssertionError("the signal was not raised")
    monkeypatch.setattr(render, "markdown", markdown)
    assert cli(["config", "doc"]) == status
    assert capsys.readouterr().err == ""
