"""The default run's policies shipped in ``docs/policies/latch_tracking/seed0|1|2`` (and the
previous default's, ``docs/policies/smooth``) load by path, recover the paper's seed spin
without the generalist's chatter, and carry the default run's configuration (the
demonstrations, the priced selection, the latch-gated tracking); the surface-rate policies
(``docs/policies/rate/seed0|1``) recover it near the best-known bound within the rate limits."""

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


@pytest.mark.parametrize(
    ("name", "seed"),
    [("latch_tracking", 0), ("latch_tracking", 1), ("latch_tracking", 2), ("smooth", 0)],
)
def test_a_shipped_default_run_flies_the_seed_spin_as_smoothly_as_the_smc(name, seed):
    """The default run's seeds (``latch_tracking``) and the previous default's (``smooth``,
    the same run with the tracking terms paid from phase 2 on)."""
    path = POLICIES / name / f"seed{seed}"
    m = _seed_spin(path)
    assert m["recovered"] and m["altitude_lost_ft"] < 4_000  # the paper's ~4,000 ft
    assert m["control_total_variation"] <= 1.2 * SMC_SEED_SPIN_TV, m
    obj = torch.load(path / "policy.pt", weights_only=True)
    assert obj["env_cfg"]["reset_mode"] == "mixed"
    cfg = yaml.safe_load((path / "config.yaml").read_text())
    assert cfg["seed"] == seed and cfg["algo"]["demos"]["n"] == 128
    assert cfg["eval"]["validation"]["smoothness"] == 0.25
    gated = cfg["reward"]["two_phase"].get("tracking_after_recovery", False)
    assert gated == (name == "latch_tracking")


def test_the_generalist_chatters_there():
    """The same measure tells the two apart: the generalist's aileron and rudder alternate at
    the control rate after the pull-out (64 rad)."""
    m = _seed_spin(POLICIES / "generalist")
    assert m["recovered"] and m["control_total_variation"] > 4 * SMC_SEED_SPIN_TV


@pytest.mark.parametrize("seed", [0, 1])
def test_a_shipped_rate_policy_recovers_the_seed_spin_near_the_bound_at_the_rate_limits(seed):
    """``docs/policies/rate/seed0|1`` (``net.action=rate``): the seed spin within 1.2x the
    best-known recovery, every command within a control period's travel at the rate limits."""
    from harv_torchrl.evaluation.bounds import load_bound
    from harv_torchrl.evaluation.scenarios import seed_aircraft
    from harv_torchrl.transforms.surface_rate import limits

    path = POLICIES / "rate" / f"seed{seed}"
    policy = make_controller(f"rl={path}")
    assert policy.action == "rate" and policy.n_obs == 11
    env = seed_env(seconds=90.0, control_period=control_period_of(policy))
    rec = simulate(env, policy)
    m = {k: float(v[0]) for k, v in rec.metrics().items()}
    best = float(load_bound(seed_aircraft().states)["altitude_lost_ft"][0])
    assert m["recovered"] and m["altitude_lost_ft"] <= 1.2 * best, (m["altitude_lost_ft"], best)
    u = rec.surfaces[0, rec.alive[0]]  # ideal surfaces: the commands, one a period
    assert bool(((u[1:] - u[:-1]).abs() <= limits()["rate"] * 0.1 + 1e-5).all())
    cfg = yaml.safe_load((path / "config.yaml").read_text())
    assert cfg["seed"] == seed and cfg["net"]["action"] == "rate"
