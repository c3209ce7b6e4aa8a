"""PPO's behaviour log-probabilities: a saturated TanhNormal mean scores its own samples wrongly
(float32 tanh rounds them to the bound); ``net.loc_bound`` keeps them invertible and the trainer
rescores every batch by the loss's own path, so each PPO ratio starts at 1."""

from __future__ import annotations

import pytest
import torch
from hydra import compose, initialize_config_dir
from torchrl.envs.utils import ExplorationType, set_exploration_type

from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.training.builders import (
    SoftBound,
    loc_scale_module,
    make_actor_critic,
    make_collector,
)
from harv_torchrl.training.errors import ConfigError
from harv_torchrl.training.trainer import Trainer

from .conftest import ROOT, TINY

NET = {"hidden": [16], "activation": "tanh", "init_log_std": -0.5}


def _saturate(actor, raw: float = 20.0) -> None:
    """A bang-bang mean: the last layer's bias at ``raw`` (pre-tanh, before any bound)."""
    net = loc_scale_module(actor).module[0]
    last = net[0][-1] if isinstance(net, torch.nn.Sequential) and isinstance(
        net[-1], SoftBound) else net[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.fill_(raw)


def _score_gap(loc_bound) -> torch.Tensor:
    env = HarvSpinEnv(num_envs=256, reset_mode="upset", seed=0, compile_plant=False)
    actor, _ = make_actor_critic(NET | {"loc_bound": loc_bound}, env)
    _saturate(actor)
    torch.manual_seed(0)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        td = actor(env.reset())
        again = actor.get_dist(td).log_prob(td["action"])
    return (td["action_log_prob"] - again).abs()


def test_an_unbounded_saturated_mean_misscores_its_samples_and_a_bounded_one_does_not():
    gap = _score_gap(None)
    assert gap.median() > 10.0  # the inverted rounded action is far from the sampled value
    assert _score_gap(4.0).max() < 0.1


def test_the_bound_keeps_the_initial_neutral_mean_and_reaches_the_travel():
    env = HarvSpinEnv(num_envs=4, reset_mode="upset", seed=0, compile_plant=False)
    torch.manual_seed(0)
    plain, _ = make_actor_critic(NET, env)
    torch.manual_seed(0)
    bounded, _ = make_actor_critic(NET | {"loc_bound": 4.0}, env)
    td = env.reset()
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        a, b = plain(td.clone())["action"], bounded(td.clone())["action"]
        torch.testing.assert_close(a, b, atol=1e-4, rtol=0)
        _saturate(bounded, 1e6)
        top = bounded(td.clone())["action"]
    low, high = env.action_spec_unbatched.space.low, env.action_spec_unbatched.space.high
    assert ((high - top) / (high - low) < 5e-4).all()  # 99.93 % of the travel


def test_a_bad_loc_bound_is_named():
    env = HarvSpinEnv(num_envs=2, reset_mode="upset", seed=0, compile_plant=False)
    with pytest.raises(ConfigError, match=r"net.loc_bound must be > 0.*-1"):
        make_actor_critic(NET | {"loc_bound": -1}, env)


def test_the_trainer_rescores_a_batch_so_the_first_ratio_is_one(tmp_path):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="config",
                      overrides=[*TINY, "net.loc_bound=null", "logger=none", "env.num_envs=32",
                                 "algo.frames_per_batch=256", "algo.minibatch_size=256"])
    trainer = Trainer(cfg, tmp_path)
    _saturate(trainer.actor)
    collector = make_collector(trainer.env, trainer.actor, trainer.algo, total_frames=256)
    try:
        batch = next(iter(collector))
    finally:
        collector.shutdown()
    flat = batch.reshape(-1)
    with torch.no_grad():
        stale = trainer.loss(flat.clone())
        trainer._rescore(batch)
        fresh = trainer.loss(batch.reshape(-1))
    assert trainer._rescore_gap > 10.0
    assert stale["kl_approx"].abs() > 10.0  # before: "KL" of an unchanged policy
    assert fresh["kl_approx"].abs() < 1e-4 and fresh["clip_fraction"] == 0
