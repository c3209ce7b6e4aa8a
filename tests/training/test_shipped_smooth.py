"""The default run's policies shipped in ``docs/policies/smooth/seed0|1|2`` load by path,
recover the paper's seed spin without the previous default's chatter, and carry the default
run's configuration (the demonstrations and the priced selection)."""

from __future__ import annotations

import pytest
import torch
import yaml

from harv_torchrl.controllers import make_controller
from harv_torchrl.evaluation.scenarios import control_period_of, seed_env
from harv_torchrl.evaluation.simulate import simulate

from .conftest import ROOT

POLICIES = ROOT / "docs" / "policies"
#: The SMC's surface total variation over the seed spin's 90 s (docs/evaluation.md), rad.
SMC_SEED_SPIN_TV = 7.36


def _seed_spin(path):
    policy = make_controller(f"rl={path}")
    env = seed_env(seconds=90.0, control_period=control_period_of(policy))
    return {k: float(v[0]) for k, v in simulate(env, policy).metrics().items()}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_shipped_default_run_flies_the_seed_spin_as_smoothly_as_the_smc(seed):
    path = POLICIES / "smooth" / f"seed{seed}"
    m = _seed_spin(path)
    assert m["recovered"] and m["altitude_lost_ft"] < 4_000  # the paper's ~4,000 ft
    assert m["control_total_variation"] <= 1.2 * SMC_SEED_SPIN_TV, m
    obj = torch.load(path / "policy.pt", weights_only=True)
    assert obj["env_cfg"]["reset_mode"] == "mixed"
    cfg = yaml.safe_load((path / "config.yaml").read_text())
    assert cfg["seed"] == seed and cfg["algo"]["demos"]["n"] == 128
    assert cfg["eval"]["validation"]["smoothness"] == 0.25


def test_the_previous_default_chatters_there():
    """The same measure tells the two apart: the generalist's aileron and rudder alternate at
    the control rate after the pull-out (64 rad)."""
    m = _seed_spin(POLICIES / "generalist")
    assert m["recovered"] and m["control_total_variation"] > 4 * SMC_SEED_SPIN_TV
