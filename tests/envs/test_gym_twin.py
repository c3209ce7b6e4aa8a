"""Contracts of the Gymnasium twin ``harv_torchrl/HarvSpin-v0``: it passes Gymnasium's own env
checker, with ``fast=False`` it is the TorchRL env bit for bit (same trajectory and reward for the
same seed and actions; its default fast path is held to the batched env in
``test_single_aircraft.py``), and Stable-Baselines3's PPO trains on it."""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import step_mdp

from harv_torchrl.envs.gym_env import ENV_ID
from harv_torchrl.transforms import reward_transforms

from ._states import BANK_SIZE

#: check_env's advice that does not apply: the paper's action limits are asymmetric radians and
#: the terminal observation may lie outside Table 1's ranges, so the Box is unbounded.
ADVISORY = (
    "symmetric and normalized space",
    "minimum value is -infinity",
    "maximum value is infinity",
)


def test_gym_twin_passes_gymnasium_env_checker(spin_env_factory):
    env = gymnasium.make(ENV_ID, bank_size=BANK_SIZE)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # raises on a failed check (e.g. reset not seed-deterministic)
    unexpected = [str(w.message) for w in caught if not any(a in str(w.message) for a in ADVISORY)]
    assert unexpected == []
    torchrl_env = spin_env_factory(1, seed=0)
    np.testing.assert_array_equal(env.action_space.low, torchrl_env.action_spec.space.low[0])
    np.testing.assert_array_equal(env.action_space.high, torchrl_env.action_spec.space.high[0])


def test_gym_twin_trajectory_equals_torchrl_env_trajectory(spin_env_factory):
    kwargs = dict(handover_noise=1.0, target_alpha=None)  # both draw from the seeded generator
    gym_env = gymnasium.make(
        ENV_ID, bank_size=BANK_SIZE, reward="pbrs", gamma=0.99, fast=False, **kwargs
    )
    assert not gym_env.unwrapped.fast
    torchrl_env = TransformedEnv(
        spin_env_factory(1, seed=5, **kwargs), reward_transforms("pbrs", gamma=0.99)
    )
    actions = np.random.default_rng(0).uniform(-0.8, 0.8, size=(8, 3)).astype(np.float32)

    obs, _ = gym_env.reset(seed=5)
    td = torchrl_env.reset()
    np.testing.assert_array_equal(obs, td["observation"][0].numpy())
    for a in actions:
        obs, reward, terminated, truncated, info = gym_env.step(a)
        td["action"] = torch.from_numpy(a).reshape(1, 3)
        td = torchrl_env.step(td)
        nxt = td["next"]
        np.testing.assert_array_equal(obs, nxt["observation"][0].numpy())
        assert reward == nxt["reward"].item()
        assert (terminated, truncated) == (nxt["terminated"].item(), nxt["truncated"].item())
        assert info["reward/shaping"] == nxt["reward_parts", "shaping"].item()
        td = step_mdp(td)


def test_stable_baselines3_ppo_trains_on_gym_twin(spin_env_factory):
    sb3 = pytest.importorskip("stable_baselines3")
    # 2 s episodes at 0.01 s per action: about ten episodes in 2048 steps
    env = gymnasium.make(ENV_ID, bank_size=BANK_SIZE, control_period=0.01, max_seconds=2.0)
    model = sb3.PPO("MlpPolicy", env, n_steps=512, batch_size=128, n_epochs=2, seed=0, device="cpu")
    from stable_baselines3.common.logger import Logger

    model.set_logger(Logger(folder=None, output_formats=[]))  # no SB3-<date> dir in /tmp
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(2048)

    assert model.num_timesteps == 2048
    changed = [not torch.equal(a, b.detach()) for a, b in zip(before, model.policy.parameters())]
    assert all(changed)  # every layer took gradient steps
    episodes = list(model.ep_info_buffer)
    assert len(episodes) >= 5
    assert all(math.isfinite(ep["r"]) and 0 < ep["l"] <= 200 for ep in episodes)
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action.astype(np.float32))
