"""Crash safety: a run killed with SIGKILL mid-training resumes from its last checkpoint and
continues the frame counter; temporaries a killed writer left are removed at the next
checkpoint."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import torch

from harv_torchrl.policies.checkpoint import atomic_save, load

from .conftest import ROOT, TINY, run_train


def test_sigkill_mid_training_then_resume_continues_from_the_last_checkpoint(tmp_path):
    run = tmp_path / "run"
    args = [
        *TINY,
        "algo.total_frames=64000",
        "checkpoint.every=1",
        "eval.every=1000",
        "eval.validation.n=0",
        "logger=none",
        f"hydra.run.dir={run}",
    ]
    proc = subprocess.Popen(
        [sys.executable, str(ROOT / "train.py"), *args],
        cwd=ROOT,
        env=os.environ | {"PYTHONWARNINGS": "ignore"},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 120
    while time.time() < deadline and not (run / "checkpoint.pt").exists():
        time.sleep(0.2)
    time.sleep(3)  # a few more checkpoints: one may be mid-write when the kill lands
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    ck = load(run)  # intact, whatever the kill interrupted
    frames = ck["frames"]
    assert 0 < frames < 64000 and frames % 64 == 0
    resumed = tmp_path / "resumed"
    out = run_train(
        [
            *TINY,
            f"algo.total_frames={frames + 128}",
            f"resume={run}",
            "eval.validation.n=0",
            "logger=none",
            f"hydra.run.dir={resumed}",
        ]
    )
    assert out.returncode == 0, out.stderr[-2000:]
    after = load(resumed)
    assert after["frames"] == frames + 128 and after["iteration"] == ck["iteration"] + 2


def test_stale_temporaries_of_dead_writers_are_removed_at_the_next_checkpoint(tmp_path):
    target = tmp_path / "checkpoint.pt"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".checkpoint.pt.tmp{dead.pid}"
    stale.write_bytes(b"half a checkpoint")
    live = tmp_path / f".checkpoint.pt.tmp{os.getppid()}"  # a running process: kept
    live.write_bytes(b"someone else's write in progress")
    atomic_save({"x": torch.ones(2)}, target)
    assert not stale.exists() and live.exists()
    assert torch.equal(torch.load(target, weights_only=True)["x"], torch.ones(2))
