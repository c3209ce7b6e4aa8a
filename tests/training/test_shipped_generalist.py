"""The generalist shipped in ``docs/policies/generalist`` (the previous default run, and a warm
start of the default's demonstrations)
loads by path and recovers a handful of fixed departures (``tests/data/fixed_departures.csv``,
drawn from the held-out departure distribution with a seed no benchmark uses), flown
deterministically on the nominal plant, as ``harv evaluate`` flies them."""

from __future__ import annotations

import json

import pytest
import torch

from harv_torchrl.controllers import make_controller
from harv_torchrl.evaluation.scenarios import (
    control_period_of,
    load_initial_states,
    scenario_states,
    states_env,
)
from harv_torchrl.evaluation.simulate import simulate

from .conftest import ROOT

SHIPPED = ROOT / "docs" / "policies" / "generalist"
FIXED = ROOT / "tests" / "data" / "fixed_departures.csv"


def _fly(states, seconds=40.0, robust=False):
    policy = make_controller(f"rl={SHIPPED}")
    env = states_env(
        states, seconds=seconds, robust=robust, control_period=control_period_of(policy)
    )
    return simulate(env, policy, stop_when_settled=True).metrics()


def test_the_shipped_generalist_recovers_fixed_departures():
    states = load_initial_states(FIXED)
    m = _fly(states.float())
    assert m["recovered"].all(), m["recovered"]
    assert (m["altitude_lost_ft"] < 3_000).all() and (m["time_to_recover_s"] < 20).all()
    # its metadata: the run's frames and the training distribution with its randomisation
    obj = torch.load(SHIPPED / "policy.pt", weights_only=True)
    assert obj["env_cfg"]["reset_mode"] == "mixed"
    assert obj["env_cfg"]["param_spread"] == {"coef": 0.2, "mass": 0.2, "inertia": 0.2}
    assert obj["env_cfg"]["actuator"] == "rate_limited"
    assert obj["frames"] == json.loads((SHIPPED / "training_metrics.json").read_text())["frames"]


@pytest.mark.slow
def test_the_shipped_generalist_recovers_held_out_spins_with_robustness():
    x, u = scenario_states("spins", 32, seed=7)
    m = _fly(x.float(), seconds=90.0, robust=True)
    assert m["recovered"].float().mean() >= 0.95
