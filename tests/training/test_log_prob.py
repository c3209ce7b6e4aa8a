"""PPO's behaviour log-probabilities: a saturated TanhNormal mean scores its own samples wrongly
(float32 tanh rounds them to the bound); ``net.loc_bound`` keeps them invertible and the trainer
rescores every batch by the loss's own path, so each PPO ratio starts at 1."""

from __future__ import annotations

import pytest
import torch
from hydra import compose, initialize_config_dir
from torchrl.envs.utils import ExplorationType, set_exploration_type

from harv_torchrl import CONF_DIR
from harv_torchrl.checks import ConfigError
from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.policies.networks import SoftBound, loc_scale_module, make_actor_critic
from harv_torchrl.training.builders import make_collector
from harv_torchrl.training.trainer import Trainer

from .conftest import TINY

NET = {"hidden": [16], "activation": "tanh", "init_log_std": -0.5}


def _saturate(actor, raw: float = 20.0) -> None:
    """A bang-bang mean: the last layer's bias at ``raw`` (pre-tanh, before any bound)."""
    net = loc_scale_module(actor).module[0]
    last = (
        net[0][-1]
        if isinstance(net, torch.nn.Sequential) and isinstance(net[-1], SoftBound)
        else net[-1]
    )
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
    with pytest.raises(ConfigError, match=r"net.loc_bound must be in \(0, 1000\], got -1"):
        make_actor_critic(NET | {"loc_bound": -1}, env)


def _saturated_batch(tmp_path, mode: str, raw: float = 20.0):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                *TINY,
                "net.loc_bound=null",
                "logger=none",
                "env.num_envs=32",
                "algo.frames_per_batch=256",
                "algo.minibatch_size=256",
                f"algo.behaviour_log_prob={mode}",
            ],
        )
    trainer = Trainer(cfg, tmp_path)
    _saturate(trainer.actor, raw)
    collector = make_collector(trainer.env, trainer.actor, trainer.algo, total_frames=256)
    try:
        batch = next(iter(collector))
    finally:
        collector.shutdown()
    return trainer, batch


@pytest.mark.parametrize("mode", ["collected", "rescored", "drop_unscorable"])
def test_behaviour_log_prob_modes_set_the_first_ratios(tmp_path, mode):
    # a mean of 7.4 (pre-tanh): about 60 % of the frames have a sample that rounds to a bound
    trainer, batch = _saturated_batch(
        tmp_path, mode, raw=20.0 if mode != "drop_unscorable" else 7.4
    )
    key = trainer.loss.tensor_keys.sample_log_prob
    with torch.no_grad():
        own = trainer.actor.get_dist(batch).log_prob(batch["action"]).reshape(batch[key].shape)
        trainer._rescore(batch)
        log_ratio = own - batch[key]
        out = trainer.loss(batch.reshape(-1))
    assert trainer.ppo.unscorable > 0.3  # the saturated frames
    if mode == "collected":  # the collector's values: ratios of exp(-hundreds) on those frames
        assert log_ratio.min() < -10.0 and out["kl_approx"].abs() > 10.0
    elif mode == "rescored":  # every ratio starts at exactly 1
        assert log_ratio.abs().max() < 1e-5
        assert out["kl_approx"].abs() < 1e-4 and out["clip_fraction"] == 0
    else:  # drop_unscorable: those frames at exp(-50), all others at 1
        dropped = log_ratio < -49.0
        assert 0.3 < dropped.float().mean() < 0.9
        assert dropped.float().mean() == pytest.approx(trainer.ppo.unscorable)
        assert log_ratio[~dropped].abs().max() < 1e-5


def test_an_unknown_behaviour_log_prob_is_named(tmp_path):
    with pytest.raises(ConfigError, match="behaviour_log_prob='fresh' is not one of collected"):
        _saturated_batch(tmp_path, "fresh")
