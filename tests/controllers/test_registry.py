"""Contracts of ``make_controller``: every name builds a batched policy writing ``"action"``
(N, 3) within the surface limits; bad names and paths fail with errors naming them."""

from __future__ import annotations

import pytest
import torch

from harv_torchrl.controllers import (
    CONTROLLER_NAMES,
    RLController,
    controller_names,
    make_controller,
    parse_controllers,
)
from harv_torchrl.dynamics import surface_bounds
from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.policies.checkpoint import CheckpointError


@pytest.fixture(scope="module")
def upset_td():
    env = HarvSpinEnv(num_envs=5, reset_mode="upset", target_alpha=0.3, seed=3)
    return env, env.reset()


@pytest.mark.parametrize("name", ["smc", "pare", "neutral", "prospin"])
def test_every_named_controller_writes_a_bounded_batched_action(name, upset_td):
    env, td = upset_td
    out = make_controller(name)(td.clone())
    lo, hi = surface_bounds(dtype=torch.float32)
    a = out["action"]
    assert a.shape == (5, 3) and torch.isfinite(a).all()
    assert (a >= lo - 1e-6).all() and (a <= hi + 1e-6).all()
    env.step(out)  # the env accepts it as its action


def test_fixed_references_hold_their_surfaces(upset_td):
    _, td = upset_td
    assert torch.equal(make_controller("neutral")(td.clone())["action"], torch.zeros(5, 3))
    de = make_controller("prospin")(td.clone())["action"][:, 0]
    assert torch.allclose(de, torch.full((5,), -25.0 * torch.pi / 180))


def test_unknown_controller_name_is_a_clear_value_error():
    with pytest.raises(
        ValueError,
        match=r"unknown controller 'lqr'.*smc, pare, neutral, "
        r"prospin, rl=<path>",
    ):
        make_controller("lqr")
    with pytest.raises(ValueError, match="rl needs a path"):
        make_controller("rl=")


def test_missing_checkpoint_path_is_a_checkpoint_error_naming_it(tmp_path):
    missing = tmp_path / "no_such_run"
    with pytest.raises(CheckpointError, match="no_such_run"):
        make_controller(f"rl={missing}")


def test_rl_controller_loads_an_exported_policy_and_is_deterministic(tiny_policy_dir, upset_td):
    _, td = upset_td
    ctrl = make_controller(f"rl={tiny_policy_dir}")
    assert isinstance(ctrl, RLController)
    a1 = ctrl(td.clone())["action"]
    a2 = ctrl(td.clone())["action"]
    assert a1.shape == (5, 3) and torch.equal(a1, a2)


def test_parse_controllers_splits_and_rejects_empty_items():
    assert parse_controllers("smc, pare,rl=a/b") == ["smc", "pare", "rl=a/b"]
    with pytest.raises(ValueError, match="empty item"):
        parse_controllers("smc,,pare")
    assert "rl=<path>" in CONTROLLER_NAMES


def test_two_policies_keep_a_name_each():
    assert controller_names(["smc", "rl=runs/a"]) == {"smc": "smc", "rl=runs/a": "rl"}
    both = controller_names(["smc", "rl=runs/a", "rl=runs/b"])
    assert len(set(both.values())) == 3 and both["rl=runs/b"] == "rl=runs/b"


def test_rl_controller_acts_at_its_training_control_period(tmp_path):
    from harv_torchrl.evaluation.scenarios import DEFAULT_CONTROL_PERIOD, control_period_of
    from harv_torchrl.policies.networks import make_actor_critic
    from harv_torchrl.policies.policy_io import export_policy

    env = HarvSpinEnv(num_envs=1, reset_mode="upset", seed=0)
    net = {"hidden": [8], "activation": "tanh"}
    actor, _ = make_actor_critic(net, env, obs_key="observation_norm")
    export_policy(tmp_path, actor, env, "", net, {"control_period": 0.1}, 0)
    assert control_period_of(make_controller(f"rl={tmp_path}")) == 0.1
    assert control_period_of(make_controller("pare")) == DEFAULT_CONTROL_PERIOD
