"""Opt-in (``pytest -m slow``): ``python train.py`` on its default configuration trains the
smooth generalist.

27-28 minutes on a 2-core CPU beside a second run (the demonstrations' bound ships with the
package). The criteria are docs/experiments.md's ("The smooth default"): evaluated
deterministically, the final policy recovers the seed spin within the paper's ~4,000 ft
(alpha_d = 0.3 rad: |omega| < 0.17 rad/s, alpha within 2 deg of alpha_d, |beta| < 2 deg,
|mu| < 5 deg, held 2 s); the policy kept as ``best_policy.pt`` recovers at least 95 % of the
validation split (departures and noisy spins of the training distribution, a seed of their
own) and flies it smoothly (the 90th percentile of the surfaces' total variation near the
10-rad allowance; the shipped seeds: 8.2 and 9.9 rad). The idle glide after a recovery reaches
the ground within the 90 s, so the minimum altitude is not a criterion.
"""

from __future__ import annotations

import json

import pytest

from .conftest import run_train


@pytest.mark.slow
def test_default_training_run_trains_the_generalist(tmp_path):
    proc = run_train(["progress=false", f"hydra.run.dir={tmp_path}"], timeout=4 * 3600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["recovered"] and 0 < m["altitude_lost_ft"] < 4_000, m  # shipped: 3,393, 3,677 ft
    best = json.loads((tmp_path / "best_metrics.json").read_text())
    assert best["validation_success_rate"] >= 0.95, best
    # smooth: TV90 within e**0.4 of the 10-rad allowance (14.9 rad; shipped 8.2 and 9.9 rad)
    assert best["validation_smoothness_penalty"] <= 0.1, best
    assert (tmp_path / "best_policy.pt").exists() and (tmp_path / "policy.pt").exists()
