"""Analytic policy gradients (``algo=apg``): gradients through the real env stay finite, a few
windows improve the policy's return from fixed states, and the trainer runs it end to end with
the same logging and checkpoints as PPO."""

from __future__ import annotations

import math

import pytest
import torch
from hydra import compose, initialize_config_dir
from torchrl.envs.utils import ExplorationType, set_exploration_type

from harv_torchrl import CONF_DIR
from harv_torchrl.checks import ConfigError
from harv_torchrl.policies.networks import make_actor_critic
from harv_torchrl.policies.policy_io import find_obs_norm
from harv_torchrl.training.apg import APG
from harv_torchrl.training.builders import make_env
from harv_torchrl.training.schema import validate_apg
from harv_torchrl.training.trainer import Trainer

from .conftest import TINY, TINY_APG, tiny_config


def _cfg(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=["env=spin", "algo=apg", *overrides])


def _return(env, actor, states_seed: int, steps: int) -> float:
    """Mean undiscounted reward of the deterministic policy over ``steps`` from fixed resets."""
    env.base_env.set_seed(states_seed)
    total = 0.0
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        for _ in range(steps):
            td = env.step(actor(td))
            total += float(td["next", "reward"].mean())
            td = td["next"]
    return total / steps


def test_apg_windows_improve_the_return_from_fixed_states_with_finite_gradients():
    torch.manual_seed(0)
    cfg = _cfg(
        "env.num_envs=8",
        "env.compile_plant=false",
        "env.stagger_start=false",
        "algo.apg.horizon=8",
        "algo.apg.norm_warmup_steps=8",
    )
    env = make_env(cfg.env, cfg.reward, gamma=float(cfg.algo.gamma), seed=0)
    actor, critic = make_actor_critic(cfg.net, env, critic_key="privileged")
    algo = dict(cfg.algo)
    algo["apg"] = dict(cfg.algo.apg)
    apg = APG(env, actor, critic, algo, find_obs_norm(env))
    apg._start()  # the norm's statistics, then frozen: the fixed-state return is comparable
    before = _return(env, actor, 123, 8)
    apg.td = env.reset()
    norms = []
    for _ in range(6):
        _, stats, batch = apg.window(5e-3)
        norms.append(stats["apg/grad_norm"])
        assert batch.batch_size == torch.Size([8, 8])
    after = _return(env, actor, 123, 8)
    assert all(math.isfinite(g) and g > 0 for g in norms) and apg.skipped == 0
    assert after > before, (before, after)


def test_trainer_runs_apg_with_the_ppo_logging_and_checkpoints(tmp_path):
    from harv_torchrl.policies import checkpoint as ckpt

    tiny = [
        o
        for o in TINY
        if not o.startswith(
            (
                "algo.frames_per_batch",
                "algo.minibatch",
                "algo.total_frames",
                "algo.teacher",
                "algo.critic_warmup",
                "eval.validation",
                "env.departure_bank_size",
            )
        )
    ]
    cfg = _cfg(
        *tiny,
        "algo.total_frames=64",
        "algo.apg.horizon=4",
        "eval.every=4",
        "algo.apg.norm_warmup_steps=2",
        "eval.validation.n=0",
        "logger=csv",
    )
    trainer = Trainer(cfg, tmp_path / "run")
    history = []
    trainer.fit(callback=history.append)
    assert trainer.frames == 64 and len(history) == 4  # 4 windows of 4 steps of 4 aircraft
    assert all(math.isfinite(h["apg/grad_norm"]) for h in history)
    assert {"apg/actor_loss", "apg/critic_loss", "charts/fps", "time/backward_s"} <= set(
        history[-1]
    )
    state = ckpt.load(tmp_path / "run" / ckpt.CHECKPOINT_NAME)
    assert set(state["optimizer"]) == {"actor_opt", "critic_opt", "skipped"}
    assert (tmp_path / "run" / "policy.pt").is_file()


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("algo.smoothness.spatial=0.1", "algo.smoothness applies to PPO and the warm start"),
        ("algo.exploration.color=1.0", "algo.exploration is PPO's collection noise"),
    ],
)
def test_ppo_only_options_are_refused(tmp_path, override, message):
    with pytest.raises(ConfigError, match=message):
        Trainer(tiny_config(["algo=apg", "env=spin", override], TINY_APG), tmp_path)


@pytest.mark.parametrize(
    "block, needle",
    [
        ({"horizon": 0}, "algo.apg.horizon must be in [1, 10000], got 0"),
        ({"lmbda": 2.0}, "algo.apg.lmbda must be in [0, 1], got 2.0"),
        ({"windo": 3}, "algo.apg.windo is not an option of algo.apg; choose from critic_epochs"),
    ],
)
def test_bad_apg_settings_are_one_line_errors(block, needle):
    with pytest.raises(ConfigError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        validate_apg(block)
