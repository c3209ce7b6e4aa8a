"""Stops: the first SIGINT/SIGTERM lets the loop checkpoint after its iteration, a second one
interrupts at once, and so does the first one inside ``immediate`` (the demonstrations' bound,
minutes of work that no checkpoint keeps); ``train.py`` then exits 130 with one line."""

from __future__ import annotations

import os
import signal

import pytest

import harv_torchrl.training as training
from harv_torchrl.training.stop import StopFlag


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_the_first_signal_sets_the_flag_and_a_second_interrupts(sig):
    with StopFlag() as flag:
        os.kill(os.getpid(), sig)
        assert flag.stop
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), sig)
    assert signal.getsignal(sig) is not flag._handle  # the old handler is back


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_inside_immediate_the_first_signal_interrupts(sig):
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


def test_an_interrupted_run_exits_130_with_one_line(monkeypatch, capsys, tmp_path):
    def interrupted(cfg, run_dir):
        raise KeyboardInterrupt

    monkeypatch.setattr(training, "run", interrupted)
    code, metrics = training.main_entry({}, tmp_path)
    err = capsys.readouterr().err
    assert (code, metrics) == (130, {})
    assert err == "train.py: interrupted; the last checkpoint, if any, is intact\n"
