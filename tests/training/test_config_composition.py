"""Hydra composes every option of every group, and each builder instantiates from it."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_dir
from torchrl.modules import MLP, set_recurrent_mode
from torchrl.objectives import ClipPPOLoss

from harv_torchrl import CONF_DIR
from harv_torchrl.policies.networks import make_actor_critic, recurrent_transforms
from harv_torchrl.training.builders import (
    make_collector,
    make_env,
    make_loss,
    make_optimizer,
)
from harv_torchrl.training.overrides import GROUPS, options

CONF = CONF_DIR


def _compose(overrides):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def test_every_group_has_the_promised_options():
    assert set(options(CONF, "env")) >= {"spin", "upset", "departure", "mixed"}
    assert set(options(CONF, "reward")) == {"pbrs", "two_phase", "pbrs_smooth", "paper"}
    assert set(options(CONF, "net")) >= {"64x64", "256x128", "256x256"}
    assert options(CONF, "algo") == ["apg", "ppo", "ppo_paper", "ppo_teacher"]
    assert set(options(CONF, "logger")) == {"tensorboard", "csv", "none"}


def test_defaults_are_the_papers_choices():
    cfg = _compose([])
    assert cfg.reward.name == "pbrs" and list(cfg.net.hidden) == [256, 128]
    assert cfg.net.activation == "tanh" and cfg.algo.gamma == 0.995
    paper = _compose(["algo=ppo_paper"]).algo
    assert paper.lr == 5e-5 and paper.gamma == 0.99  # the paper's PPO settings
    printed = _compose(["reward=paper"]).reward  # the paper's reward weights exactly
    assert (printed.two_phase.w_alpha, printed.two_phase.w_beta, printed.two_phase.w_mu) == (
        1.0,
        0.0,
        0.0,
    )
    assert (printed.shaping.scale, printed.shaping.w_beta, printed.shaping.w_mu) == (1.0, 0, 0)
    assert printed.altitude is None  # the paper's reward never sees altitude
    assert not printed.two_phase.tracking_after_recovery  # it tracks from phase 2 on
    assert cfg.reward.two_phase.tracking_after_recovery  # the default: only after the latch
    assert _compose(["reward=pbrs_smooth"]).reward.two_phase.tracking_after_recovery
    assert not _compose(["reward=two_phase"]).reward.two_phase.tracking_after_recovery  # no shaping
    assert cfg.reward.altitude.measured_to is None  # null: to the latch, as configs before it
    assert printed.action_rate is None
    assert cfg.logger.backend == "tensorboard" and cfg.threads == 1


@pytest.mark.parametrize("group,option", [(g, o) for g in GROUPS for o in options(CONF, g)])
def test_each_option_composes_and_builds(group, option):
    cfg = _compose(
        [
            f"{group}={option}",
            "env.num_envs=2",
            "env.bank_size=2",
            "env.compile_plant=false",
            "algo.frames_per_batch=8",
            "algo.minibatch_size=4",
            "algo.total_frames=8",
            "++env.departure_bank_size=16",
        ]
    )
    assert cfg[group] is not None
    env = make_env(cfg.env, cfg.reward, gamma=cfg.algo.gamma, seed=0)
    actor, critic = make_actor_critic(cfg.net, env, critic_key=cfg.algo.critic_input)
    recurrent = recurrent_transforms(actor)  # net=gru|lstm: InitTracker + hidden-state primer
    assert bool(recurrent) == (cfg.net.get("recurrent") is not None)
    for t in recurrent:
        env.append_transform(t)
    loss, gae = make_loss(cfg.algo, actor, critic)
    assert isinstance(loss, ClipPPOLoss)
    # the default critic reads the privileged input (observation + altitude + latch)
    assert critic.in_keys == [cfg.algo.critic_input] == ["privileged"]
    assert critic.module[0].in_features == 13 and actor.in_keys[0] == "observation"
    assert len(actor.in_keys) == (1 if not recurrent else 3 if cfg.net.recurrent == "gru" else 4)
    make_optimizer(loss, cfg.algo)
    collector = make_collector(env, actor, cfg.algo)
    batch = next(iter(collector))
    collector.shutdown()
    assert batch.numel() == 8
    gae(batch)
    with set_recurrent_mode(bool(recurrent)):  # a recurrent actor replays whole rows
        out = loss(batch if recurrent else batch.reshape(-1))
    assert out["loss_objective"].isfinite() and out["loss_critic"].isfinite()
    # The reward option swaps transforms, never physics: the parts present follow the name.
    parts = set(batch["next", "reward_parts"].keys())
    expect = {
        "pbrs": {"two_phase", "shaping"},
        "two_phase": {"two_phase"},
        "pbrs_smooth": {"two_phase", "shaping", "action_rate"},
    }[cfg.reward.name]
    for extra in ("altitude", "action_rate"):
        if cfg.reward.get(extra) is not None:
            expect = expect | {extra}
    assert parts == expect
    # the paper's reward is exactly the paper's: no altitude term, no action-rate penalty
    paper = group == "reward" and option == "paper"
    assert ("altitude" in parts) == (not paper) and ("action_rate" in parts) == (not paper)
    if "action_rate" in parts:  # the default's light anti-chatter weight; pbrs_smooth's 1.0
        weight = next(
            t.weight for t in env.transform.modules() if type(t).__name__ == "ActionRatePenalty"
        )
        assert weight == (1.0 if cfg.reward.name == "pbrs_smooth" else 0.01)
    if group == "net":
        mlp = next(m for m in actor.modules() if isinstance(m, MLP))
        widths = [m.out_features for m in mlp if hasattr(m, "out_features")]
        assert widths[:-1] == list(cfg.net.hidden)
        assert mlp[0].in_features == (cfg.net.recurrent_size if recurrent else 11)


def test_env_and_logger_nodes_are_structured_configs_that_hydra_instantiates(tmp_path):
    from hydra.utils import instantiate

    from harv_torchrl.checks import ConfigError
    from harv_torchrl.envs import EnvConfigError, EnvOptions, options_from_config
    from harv_torchrl.training.builders import make_logger
    from harv_torchrl.training.logging import RunLogger

    cfg = _compose(["env=departure", "env.num_envs=8"])
    opts = instantiate(cfg.env, _convert_="all")  # the node itself names its class
    assert isinstance(opts, EnvOptions) and opts == options_from_config(cfg.env)
    assert (opts.name, opts.reset_mode, opts.num_envs) == ("departure", "departure", 8)
    with pytest.raises(EnvConfigError, match=r"^env\.num_env is not an env option; choose from"):
        options_from_config(cfg.env, num_env=3)
    with pytest.raises(EnvConfigError, match=r"not EnvOptions or a subclass"):
        options_from_config({"_target_": "harv_torchrl.envs.HarvSpinEnv"})
    logger = make_logger(_compose(["logger=csv"]).logger, tmp_path)
    assert isinstance(logger, RunLogger) and logger.backend == "csv"
    with pytest.raises(ConfigError, match="unknown logger 'wandb'"):
        make_logger({"backend": "wandb"}, tmp_path)
