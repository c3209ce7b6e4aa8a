"""Family A end to end (opt-in, ``-m slow``: two tiny trainings): a finished run directory is
refused for another config in one line, before any training, and ``resume=`` of that same
directory still continues it."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from ._harness import digest, refused

# the training tests' tiny run (tests/ is not a package, so by path)
_spec = importlib.util.spec_from_file_location(
    "_training_conftest", Path(__file__).resolve().parents[1] / "training" / "conftest.py"
)
_training = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_training)
TINY, run_train = _training.TINY, _training.run_train


@pytest.mark.slow
def test_a_finished_run_dir_refuses_another_config_and_resumes_its_own(tmp_path):
    run = tmp_path / "run"
    first = run_train([*TINY, f"hydra.run.dir={run}"])
    assert first.returncode == 0, first.stderr[-3000:]
    before = digest(run)
    other = run_train([*TINY, "net=64x64", f"hydra.run.dir={run}"])
    refused(other.returncode, other.stderr, "with other overrides", "only now: net=64x64")
    assert digest(run) == before  # refused before Hydra rewrote .hydra/
    again = run_train([*TINY, "algo.total_frames=192", f"resume={run}", f"hydra.run.dir={run}"])
    assert again.returncode == 0, again.stderr[-3000:]
