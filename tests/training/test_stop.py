"""Stops: the first SIGINT/SIGTERM lets the loop checkpoint after its iteration, a second one
interrupts at once, and so does the first one inside ``immediate`` (the demonstrations' bound,
minutes of work that no checkpoint keeps); ``train.py`` then exits 130 with one line."""

from __future__ import annotations

import os
import signal

import pytest

import harv_torchrl.training as training
from harv_torchrl.training.stop import StopFlag


@pytest.fixture(autouse=True)
def harmless():
    """A handler of our own under StopFlag's, so a signal it failed to catch fails the test
    instead of stopping the test run; the previous ones are put back after."""
    seen: list[int] = []
    old = {s: signal.signal(s, lambda signum, frame: seen.append(signum)) for s in SIGNALS}
    yield seen
    for s, h in old.items():
        signal.signal(s, h)


SIGNALS = (signal.SIGINT, signal.SIGTERM)


@pytest.mark.parametrize("sig", SIGNALS)
def test_the_first_signal_sets_the_flag_and_a_second_interrupts(sig, harmless):
    before = signal.getsignal(sig)
    with StopFlag() as flag:
        os.kill(os.getpid(), sig)
        assert flag.stop
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), sig)
    assert signal.getsignal(sig) == before and not harmless  # the old handler is back


@pytest.mark.parametrize("sig", SIGNALS)
def test_inside_immediate_the_first_signal_interrupts(sig, harmless):
    with StopFlag() as flag:
        with pytest.raises(KeyboardInterrupt):
            with flag.immediate():
                os.kill(os.getpid(), sig)
        assert flag.stop
    with StopFlag() as flag:
        with flag.immediate():
            pass
        os.kill(os.getpid(), sig)  # after it, a flag again
        assert flag.stop
    assert not harmless  # StopFlag caught every signal


def test_an_interrupted_run_exits_130_with_one_line(monkeypatch, capsys, tmp_path):
    def interrupted(cfg, run_dir):
        raise KeyboardInterrupt

    monkeypatch.setattr(training, "run", interrupted)
    code, metrics = training.main_entry({}, tmp_path)
    err = capsys.readouterr().err
    assert (code, metrics) == (130, {})
    assert err == "train.py: interrupted; the last checkpoint, if any, is intact\n"
