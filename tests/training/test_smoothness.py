"""``algo.smoothness`` (CAPS): the two terms against hand computation on a real actor, that
descending them smooths the policy, their checks, and a tiny training run with them on."""

from __future__ import annotations

import math

import pytest
import torch

from harv_torchrl.checks import ConfigError
from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.policies.networks import make_actor_critic
from harv_torchrl.training.schema import validate_smoothness
from harv_torchrl.training.smoothness import Smoothness
from harv_torchrl.training.trainer import Trainer

from .conftest import tiny_config


@pytest.fixture(scope="module")
def actor():
    torch.manual_seed(0)
    env = HarvSpinEnv(num_envs=1, reset_mode="upset", seed=0)
    actor, _ = make_actor_critic({"hidden": [16, 16], "activation": "tanh"}, env)
    with torch.no_grad():  # a policy with some gain (the initial last layer is scaled by 0.01)
        for p in actor.parameters():
            p.add_(0.5 * torch.randn_like(p))
    return actor


def _mean(actor, obs):
    """The actor's deterministic action in half-travel units, through its own TanhNormal."""
    td = actor(_td(obs))
    return torch.tanh(td["loc"])


def _td(obs):
    from tensordict import TensorDict

    return TensorDict({"observation": obs}, batch_size=obs.shape[:1])


def test_terms_equal_the_hand_computed_mean_distances(actor):
    g = torch.Generator().manual_seed(3)
    obs, nxt = torch.randn(64, 11, generator=g), torch.randn(64, 11, generator=g)
    sm = Smoothness(actor, {"temporal": 2.0, "spatial": 0.5, "sigma": 0.1})
    total, parts = sm.loss(obs, nxt, generator=torch.Generator().manual_seed(7))
    eps = torch.randn(obs.shape, generator=torch.Generator().manual_seed(7))
    a = _mean(actor, obs)
    temporal = (a - _mean(actor, nxt)).norm(dim=-1).mean()
    spatial = (a - _mean(actor, obs + 0.1 * eps)).norm(dim=-1).mean()
    temporal, spatial = float(temporal.detach()), float(spatial.detach())
    assert math.isclose(parts["smooth_temporal"], temporal, rel_tol=1e-5)
    assert math.isclose(parts["smooth_spatial"], spatial, rel_tol=1e-5)
    assert math.isclose(float(total.detach()), 2.0 * temporal + 0.5 * spatial, rel_tol=1e-5)
    # without successors the temporal term is skipped; the mean action of equal states is equal
    _, parts = sm.loss(obs)
    assert set(parts) == {"smooth_spatial"}
    assert Smoothness(actor, {"temporal": 1.0}).loss(obs, obs)[1]["smooth_temporal"] < 1e-5


def test_descending_the_regulariser_lowers_the_policy_gain(actor):
    """A few Adam steps on the spatial term alone shrink how far the mean action moves for a
    fixed small perturbation of the state (the local gain the chatter comes from)."""
    import copy

    mine = copy.deepcopy(actor)
    sm = Smoothness(mine, {"spatial": 1.0, "sigma": 0.05})
    g = torch.Generator().manual_seed(11)
    obs = torch.randn(256, 11, generator=g)
    probe = obs + 0.05 * torch.randn(obs.shape, generator=g)

    def gain():
        with torch.no_grad():
            return float((_mean(mine, obs) - _mean(mine, probe)).norm(dim=-1).mean())

    before = gain()
    opt = torch.optim.Adam(sm.net.parameters(), lr=1e-2)
    for _ in range(50):
        loss, _ = sm.loss(obs)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert gain() < 0.5 * before


@pytest.mark.parametrize(
    ("block", "message"),
    [
        (
            {"temporl": 1.0},
            "algo.smoothness.temporl is not an option of algo.smoothness; choose from sigma",
        ),
        ({"temporal": -1.0}, "algo.smoothness.temporal must be in [0, 100], got -1.0"),
        ({"spatial": float("nan")}, "algo.smoothness.spatial must be finite, got nan"),
        ({"sigma": 0.0}, "algo.smoothness.sigma must be in (0, 10], got 0.0"),
        ({"sigma": "abc"}, "algo.smoothness.sigma must be a number, got 'abc'"),
        ({"temporal": True}, "algo.smoothness.temporal must be a number, got True"),
    ],
)
def test_bad_blocks_name_the_key(block, message):
    with pytest.raises(ConfigError, match=None) as err:
        validate_smoothness(block)
    assert str(err.value).startswith(message)


def test_defaults_are_off_and_complete():
    assert validate_smoothness(None) == {
        "temporal": 0.0,
        "spatial": 0.0,
        "sigma": 0.05,
        "warm_start": False,
    }
    env = HarvSpinEnv(num_envs=1, reset_mode="upset", seed=0)
    gru, _ = make_actor_critic({"hidden": [8], "recurrent": "gru", "recurrent_size": 8}, env)
    assert not Smoothness(gru, None, recurrent=True).active  # off: any actor
    with pytest.raises(ConfigError, match="MLP policies only"):
        Smoothness(gru, {"temporal": 0.1}, recurrent=True)


_cfg = tiny_config


def test_a_tiny_run_with_both_terms_logs_them(tmp_path):
    """The default warm start (with the spatial term in the imitation) and PPO with both terms: the
    policy iterations log finite, positive ``losses/smooth_*``; the critic-only one none."""
    on = [
        "algo.smoothness.temporal=0.5",
        "algo.smoothness.spatial=0.5",
        "algo.smoothness.warm_start=true",
        "eval.every=100",
    ]
    trainer = Trainer(_cfg([*on, "eval.validation.n=0"]), tmp_path / "on")
    trainer.fit()
    first, *policy_iters = trainer.history
    assert "losses/smooth_temporal" not in first  # critic_warmup_iters=1: critic only
    assert len(policy_iters) == 2
    for s in policy_iters:
        assert math.isfinite(s["losses/smooth_temporal"]) and s["losses/smooth_temporal"] > 0
        assert math.isfinite(s["losses/smooth_spatial"]) and s["losses/smooth_spatial"] > 0
