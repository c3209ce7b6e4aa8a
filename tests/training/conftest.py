from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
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


#: :data:`TINY` for ``algo=apg env=spin`` runs: without the departure bank's and the warm
#: start's overrides, which those configs do not take.
TINY_APG = [o for o in TINY if not o.startswith(("env.departure", "algo.teacher"))]


def tiny_config(extra=(), base=TINY):
    """The composed training config of ``base`` (default :data:`TINY`), no logger, 192 frames,
    then ``extra``: a real Hydra composition, for tests that build a ``Trainer`` in-process."""
    from hydra import compose, initialize_config_dir

    from harv_torchrl import CONF_DIR

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(
            config_name="config",
            overrides=[*base, "logger=none", "algo.total_frames=192", *extra],
        )


def _train_command(args: list[str]) -> tuple[list[str], dict]:
    """``train.py`` with ``args`` in this interpreter, and its environment."""
    env = os.environ | {"PYTHONWARNINGS": "ignore", "HYDRA_FULL_ERROR": "0"}
    return [sys.executable, str(ROOT / "train.py"), *args], env


def run_train(args: list[str], cwd: Path = ROOT, timeout: int = 300) -> subprocess.CompletedProcess:
    cmd, env = _train_command(args)
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


#: Where the tiny run goes under the xdist controller's base temporary folder (the workers'
#: folders sit in it), and the file that says the controller started it there.
TINY_RUN_DIR, TINY_RUN_STARTED = "tiny_run", "tiny_run.started"

#: Runs a command and then marks ``sys.argv[1]``: ``.trained`` if it succeeded, else ``.failed``
#: holding the end of its stderr or the wrapper's own error (a timeout), written atomically.
_MARK = (
    "import pathlib, subprocess, sys\n"
    "d = pathlib.Path(sys.argv[1])\n"
    "try:\n"
    "    p = subprocess.run(sys.argv[2:], capture_output=True, text=True, timeout=300)\n"
    "    ok, err = p.returncode == 0, p.stderr[-3000:]\n"
    "except Exception as e:\n"
    "    ok, err = False, repr(e)\n"
    "d.mkdir(parents=True, exist_ok=True)\n"
    "if ok:\n"
    "    (d / '.trained').touch()\n"
    "else:\n"
    "    t = d / '.failed.tmp'\n"
    "    t.write_text(err)\n"
    "    t.replace(d / '.failed')\n"
)


def start_tiny_run(base: Path) -> subprocess.Popen:
    """Start the tiny run into ``base / TINY_RUN_DIR`` in the background (the xdist controller
    does, as it starts the workers: tests/conftest.py) and mark ``base / TINY_RUN_STARTED``. The
    run is a process group of its own, so :func:`stop_tiny_run` ends the training too."""
    run_dir = base / TINY_RUN_DIR
    cmd, env = _train_command([*TINY, f"hydra.run.dir={run_dir}"])
    proc = subprocess.Popen(
        [sys.executable, "-c", _MARK, str(run_dir), *cmd],
        cwd=ROOT,
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    (base / TINY_RUN_STARTED).touch()
    return proc


def stop_tiny_run(proc: subprocess.Popen) -> None:
    """Kill the background run's whole process group if it is still going (no test waited)."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory) -> Path:
    """One tiny training run for the whole session, read-only to its tests (every test that
    resumes it writes elsewhere). Under pytest-xdist the controller starts it in the background
    as it starts the workers, and each worker waits for its mark; otherwise (``-n 0``) it is
    trained here."""
    shared = tmp_path_factory.getbasetemp().parent
    if (shared / TINY_RUN_STARTED).exists():
        return _wait_for(shared / TINY_RUN_DIR)
    run_dir = tmp_path_factory.mktemp("tiny_run")
    proc = run_train([*TINY, f"hydra.run.dir={run_dir}"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    return run_dir


def _wait_for(run_dir: Path, timeout: float = 600.0) -> Path:
    done, failed = run_dir / ".trained", run_dir / ".failed"
    deadline = time.monotonic() + timeout
    while not done.exists():
        if failed.exists():
            pytest.fail(f"the tiny run failed:\n{failed.read_text()}")
        if time.monotonic() > deadline:
            pytest.fail(f"the tiny run did not finish within {timeout:.0f} s: {run_dir}")
        time.sleep(0.2)
    return run_dir
