"""Recurrent policies (``net=gru``, ``net=lstm``): the hidden state is carried step to step by
the collector, PPO's recurrent-mode replay of a collected row reproduces the actions' log-probs,
the benchmark's loop flies the same actions through :class:`Stateful`, the DAgger warm start fits
the cell, and a trained recurrent policy exports, loads and evaluates like an MLP one."""

from __future__ import annotations

import pytest
import torch
from hydra import compose, initialize_config_dir
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import set_recurrent_mode

from harv_torchrl import CONF_DIR
from harv_torchrl.checks import ConfigError
from harv_torchrl.controllers import make_controller
from harv_torchrl.evaluation.scenarios import scenario_states, states_env
from harv_torchrl.evaluation.simulate import simulate
from harv_torchrl.policies.networks import (
    Stateful,
    make_actor_critic,
    recurrent_module,
    recurrent_transforms,
)
from harv_torchrl.training.builders import make_collector, make_env, make_loss
from harv_torchrl.training.export import export
from harv_torchrl.training.teacher import dagger
from harv_torchrl.training.trainer import Trainer

from .conftest import TINY

ALGO = {
    "frames_per_batch": 96,
    "total_frames": 96,
    "lr": 3e-4,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_epsilon": 0.2,
    "epochs": 1,
    "minibatch_size": 96,
    "lr_schedule": "constant",
    "entropy_coeff": 0.0,
    "critic_coeff": 0.5,
}


def _setup(cell: str, num_envs: int = 6):
    torch.manual_seed(0)
    env = make_env(
        {"num_envs": num_envs, "reset_mode": "upset", "max_seconds": 0.8, "control_period": 0.1},
        {"name": "pbrs"},
        gamma=0.99,
        seed=3,
    )
    actor, critic = make_actor_critic(
        {"hidden": [32], "recurrent": cell, "recurrent_size": 16}, env, critic_key="privileged"
    )
    for t in recurrent_transforms(actor):
        env.append_transform(t)
    with torch.no_grad():  # the initial policy barely reads its input; make the state matter
        for m in actor.modules():
            if isinstance(m, torch.nn.Linear) and m.out_features == 3:
                m.weight.mul_(100.0)
    return env, actor, critic


@pytest.mark.parametrize("cell", ["gru", "lstm"])
def test_collector_carries_the_state_and_recurrent_replay_matches_it(cell):
    env, actor, critic = _setup(cell)
    rnn = recurrent_module(actor)
    keys = [k[-1] for k in rnn.out_keys[1:]]
    collector = make_collector(env, actor, ALGO)
    batch = next(iter(collector))
    collector.shutdown()
    assert batch.shape == (6, 16)
    init = batch["is_init"].squeeze(-1)
    assert init[:, 0].all() and init[:, 1:].any()  # episodes of at most 8 steps reset inside
    for k in keys:
        h, h_next = batch[k], batch["next", k]
        assert (h[init] == 0).all()  # fresh episodes start from a zero state
        assert h[~init].abs().sum() > 0
        carried = ~init[:, 1:]
        torch.testing.assert_close(h[:, 1:][carried], h_next[:, :-1][carried])
    # Replaying whole rows in recurrent mode (what the PPO update does) recomputes the
    # collected actions' log-probs: the importance ratio is 1 before any update.
    loss, gae = make_loss(ALGO, actor, critic)
    gae(batch)
    with set_recurrent_mode(True):
        out = loss(batch)
    assert abs(float(out["kl_approx"])) < 1e-5
    assert float(out["clip_fraction"]) == 0.0
    # ... which a per-step replay that forgets the state would not
    stale = batch.clone()
    for k in keys:
        stale.set(k, torch.zeros_like(stale[k]))
    stale.set("is_init", torch.ones_like(stale["is_init"]))
    with torch.no_grad(), set_recurrent_mode(True):
        replay = actor(batch.clone())["loc"]
    with torch.no_grad(), set_recurrent_mode(False):
        forgot = actor(stale.reshape(-1))["loc"].reshape(replay.shape)
    torch.testing.assert_close(replay, batch["loc"], rtol=1e-5, atol=1e-5)
    assert (forgot - batch["loc"]).abs().max() > 1e-2


@pytest.mark.parametrize("cell", ["gru", "lstm"])
def test_stateful_flies_the_benchmark_loop_like_the_recurrent_env(cell):
    env, actor, _ = _setup(cell, num_envs=3)
    x, u = scenario_states("departures", 3, seed=7)
    carried = states_env(x, u, seconds=1.0)
    from torchrl.envs import Compose, TransformedEnv

    recurrent_env = TransformedEnv(carried, Compose(*recurrent_transforms(actor)))
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        ref = recurrent_env.rollout(10, actor)
    plain = states_env(x, u, seconds=1.0)
    policy = Stateful(actor)
    rec = simulate(plain, policy)
    torch.testing.assert_close(rec.surfaces[:, 1:11], ref["next", "surfaces"], rtol=0, atol=1e-6)
    # a fresh reset zeroes the state again: the second flight repeats the first
    again = simulate(plain, policy)
    torch.testing.assert_close(again.surfaces, rec.surfaces)
    with pytest.raises(KeyError, match='needs "time"'):
        policy(ref[:, 0].exclude("time"))


def test_dagger_fits_a_recurrent_student(tmp_path):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                *TINY,
                "net=gru",
                "net.recurrent_size=32",
                "net.hidden=[64]",
                "env.num_envs=16",
                "algo.teacher.name=smc",  # the fit of a recurrent student, against a smooth law
                "algo.teacher.iterations=3",
                "algo.teacher.steps=12",
                "algo.teacher.epochs=6",
                "algo.teacher.minibatch_size=64",
                "logger=none",
            ],
        )
    trainer = Trainer(cfg, tmp_path)
    rnn = recurrent_module(trainer.actor)
    before = [p.clone() for p in rnn.parameters()]
    logs = []
    dagger(
        trainer.env,
        trainer.actor,
        trainer.obs_norm,
        trainer.teacher,
        log=lambda s, f: logs.append(s),
    )
    losses = [s["teacher/imitation_loss"] for s in logs]
    assert len(losses) == 3 and all(torch.isfinite(torch.tensor(losses)))
    assert losses[0] > losses[1] > losses[2] and losses[-1] < 0.7 * losses[0], losses
    assert logs[-1]["teacher/samples"] == 3 * 12 * 16
    assert any(not torch.equal(a, b) for a, b in zip(before, rnn.parameters()))


def test_a_trained_gru_policy_exports_loads_and_evaluates(tmp_path):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[*TINY, "net=gru", "net.recurrent_size=16", "net.hidden=[32]", "logger=none"],
        )
    metrics = Trainer(cfg, tmp_path).fit()
    assert "validation_success_rate" in metrics
    ctrl = make_controller(f"rl={tmp_path}")
    assert recurrent_module(ctrl.policy.policy) is not None
    x, u = scenario_states("departures", 2, seed=11)
    rec = simulate(states_env(x, u, seconds=1.0), ctrl)
    assert torch.isfinite(rec.surfaces).all()
    # the hidden state matters: the same observation gives different actions mid-flight
    assert ctrl.policy._state is not None
    assert ctrl.policy._state["recurrent_state"].abs().sum() > 0
    with pytest.raises(ValueError, match="is a recurrent policy"):  # harv export: MLPs only
        export(tmp_path)


def test_bad_recurrent_settings_are_named():
    env = make_env({"num_envs": 1, "reset_mode": "upset"}, {"name": "pbrs"}, gamma=0.99)
    with pytest.raises(ConfigError, match="net.recurrent='rnn' is not one of gru, lstm"):
        make_actor_critic({"hidden": [8], "recurrent": "rnn"}, env)
    with pytest.raises(ConfigError, match=r"net.recurrent_size must be in \[1, 4096\], got 0"):
        make_actor_critic({"hidden": [8], "recurrent": "gru", "recurrent_size": 0}, env)
