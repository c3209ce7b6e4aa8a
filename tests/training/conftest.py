from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: Overrides that make a run take seconds: 4 aircraft, 2 batches of 64 frames, 2 s evaluation.
TINY = [
    "env.num_envs=4",
    "env.bank_size=2",
    "env.compile_plant=false",
    "algo.frames_per_batch=64",
    "algo.minibatch_size=32",
    "algo.total_frames=128",
    "algo.epochs=2",
    "eval.seconds=2",
    "eval.every=1",
    "eval.validation.n=2",
    "eval.validation.spins=1",
    "eval.validation.every=2",
    "eval.validation.seconds=2",
    "env.departure_bank_size=16",
    "algo.teacher.iterations=1",
    "algo.teacher.steps=4",
    "algo.critic_warmup_iters=1",
    "algo.demos.n=0",  # the default's 128-aircraft bound: tests/training/test_demos.py has its own
    "checkpoint.every=1",
    "progress=false",
    "threads=1",
]


def run_train(args: list[str], cwd: Path = ROOT, timeout: int = 300) -> subprocess.CompletedProcess:
    env = os.environ | {"PYTHONWARNINGS": "ignore", "HYDRA_FULL_ERROR": "0"}
    return subprocess.run(
        [sys.executable, str(ROOT / "train.py"), *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory, worker_id) -> Path:
    """One tiny training run for the whole session, read-only to its tests. Under pytest-xdist
    the workers share it: the first to ask trains it into the session's common temporary folder
    under a file lock, the others wait and read it (every test that resumes it writes
    elsewhere)."""
    if worker_id == "master":  # no xdist (-n 0)
        return _train_once(tmp_path_factory.mktemp("tiny_run"))
    from filelock import FileLock  # a dependency of torch

    shared = tmp_path_factory.getbasetemp().parent
    with FileLock(str(shared / "tiny_run.lock")):
        return _train_once(shared / "tiny_run")


def _train_once(run_dir: Path) -> Path:
    """Train into ``run_dir`` unless a previous call did; a failed training is recorded there
    (``.failed``, its stderr) and fails every later call at once instead of training again."""
    done, failed = run_dir / ".trained", run_dir / ".failed"
    if failed.exists():
        pytest.fail(f"the tiny run failed in another worker:\n{failed.read_text()}")
    if not done.exists():
        shutil.rmtree(run_dir, ignore_errors=True)
        proc = run_train([*TINY, f"hydra.run.dir={run_dir}"])
        if proc.returncode != 0:
            run_dir.mkdir(parents=True, exist_ok=True)
            failed.write_text(proc.stderr[-3000:])
        assert proc.returncode == 0, proc.stderr[-3000:]
        done.touch()
    return run_dir
