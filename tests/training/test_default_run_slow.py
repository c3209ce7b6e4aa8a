"""Opt-in (``pytest -m slow``): ``python train.py`` on its default configuration solves the task.

About 20-30 minutes on a 2-core CPU. The criterion is the README's: evaluated deterministically on
the seed spin (alpha_d = 0.3 rad), the policy reaches and holds the recovered condition (|omega| <
0.17 rad/s, alpha within 2 deg of alpha_d, |beta| < 2 deg, |mu| < 5 deg, for 2 s) without hitting
the ground.
"""

from __future__ import annotations

import json

import pytest

from .conftest import run_train


@pytest.mark.slow
def test_default_training_run_recovers_from_the_seed_spin(tmp_path):
    proc = run_train(["progress=false", f"hydra.run.dir={tmp_path}"], timeout=4 * 3600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["recovered"], m
    assert 0 < m["altitude_lost_ft"] < 7_000 and m["min_altitude_ft"] > 0, m
