"""A policy or checkpoint file whose pickle runs code is refused, by every path that loads one:
``load_policy``, ``harv evaluate --controllers rl=FILE|DIR`` and ``train.py resume=``."""

from __future__ import annotations

import os

import pytest
import torch

from harv_torchrl.cli import main as harv
from harv_torchrl.policies.checkpoint import FORMAT, CheckpointError, load
from harv_torchrl.policies.policy_io import load_policy

from .conftest import TINY, run_train


class _Payload:
    """Unpickling this calls ``os.system``: a planted shell command that writes a marker."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _plant(path, marker, kind: str) -> None:
    torch.save({"format": FORMAT, "kind": kind, "payload": _Payload(str(marker))}, path)


def test_the_payload_runs_under_an_unrestricted_load(tmp_path):
    # The control: the file really is malicious (so the tests below can fail).
    marker = tmp_path / "ran"
    _plant(tmp_path / "policy.pt", marker, "policy")
    torch.load(tmp_path / "policy.pt", weights_only=False)
    assert marker.exists()


def test_load_policy_refuses_a_file_that_runs_code(tmp_path):
    marker = tmp_path / "ran"
    _plant(tmp_path / "policy.pt", marker, "policy")
    for target in (tmp_path / "policy.pt", tmp_path):  # a file and a run directory
        with pytest.raises(CheckpointError, match="refusing to load .*could run code"):
            load_policy(target)
    with pytest.raises(CheckpointError, match="posix.system|os.system"):
        load(tmp_path / "policy.pt", "policy.pt")
    assert not marker.exists()


@pytest.mark.parametrize("as_dir", [False, True])
def test_harv_evaluate_refuses_a_policy_that_runs_code(tmp_path, capsys, as_dir):
    marker = tmp_path / "ran"
    _plant(tmp_path / "policy.pt", marker, "policy")
    spec = tmp_path if as_dir else tmp_path / "policy.pt"
    rc = harv(
        [
            "evaluate",
            "--controllers",
            f"rl={spec}",
            "--out",
            str(tmp_path / "report"),
            "--seconds",
            "1",
            "--no-progress",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("harv: error: refusing to load")
    assert err.strip().count("\n") == 0
    assert not marker.exists()


def test_train_resume_refuses_a_checkpoint_that_runs_code(tmp_path):
    marker = tmp_path / "ran"
    _plant(tmp_path / "checkpoint.pt", marker, "training")
    proc = run_train([*TINY, f"resume={tmp_path}", f"hydra.run.dir={tmp_path / 'run'}"])
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert proc.stderr.startswith("train.py: error: refusing to load")
    assert proc.stderr.strip().count("\n") == 0
    assert not marker.exists()


def test_real_checkpoints_and_policies_still_load(tiny_run):
    # The project's own files are plain data: the restricted loader reads them whole.
    ck = load(tiny_run)
    assert ck["kind"] == "training" and isinstance(ck["optimizer"], dict)
    policy, info = load_policy(tiny_run, name="policy.pt")
    assert info["frames"] == ck["frames"]
    assert load_policy(tiny_run)[1]["file"].endswith("best_policy.pt")
