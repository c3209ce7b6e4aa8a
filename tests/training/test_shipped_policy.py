"""The policy shipped in ``docs/policies/default_run`` (the earlier default run,
docs/experiments.md) loads by path and, flown deterministically on the seed spin, recovers as
docs/experiments.md says.

Loading and acting is a default test; the 90 s flight (about a minute eager) is opt-in (slow).
"""

from __future__ import annotations

import json

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from harv_torchrl.evaluation.scenarios import seed_env
from harv_torchrl.evaluation.simulate import simulate
from harv_torchrl.policies.policy_io import load_policy

from .conftest import ROOT

SHIPPED = ROOT / "docs" / "policies" / "default_run"


def test_shipped_policy_loads_and_commands_surfaces_within_bounds():
    policy, info = load_policy(SHIPPED)
    assert info["frames"] == json.loads((SHIPPED / "metrics.json").read_text())["frames"]
    env = seed_env(info["env_cfg"], seconds=1.0)
    td = env.reset()
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        action = policy(td)["action"]
    lo, hi = env.action_spec.space.low, env.action_spec.space.high
    assert ((action >= lo) & (action <= hi)).all()
    # at handover the spin is still on: the policy does not command neutral surfaces
    assert action.abs().max() > 0.05


@pytest.mark.slow
def test_shipped_policy_recovers_the_seed_spin_as_the_readme_reports():
    policy, info = load_policy(SHIPPED)
    rec = simulate(seed_env(info["env_cfg"], seconds=90.0), policy)
    m = {k: v[0].item() for k, v in rec.metrics().items()}
    readme = json.loads((SHIPPED / "metrics.json").read_text())
    assert m["recovered"] and m["min_altitude_ft"] > 0
    assert m["time_to_recover_s"] == pytest.approx(readme["time_to_recover_s"], abs=0.5)
    assert m["altitude_lost_ft"] == pytest.approx(readme["altitude_lost_ft"], rel=0.02)
