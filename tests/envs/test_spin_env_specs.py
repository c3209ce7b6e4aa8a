"""Spec contracts of ``HarvSpinEnv``: what a rollout returns matches the declared specs
(TorchRL's ``check_env_specs`` steps the env and compares every entry's shape, dtype and domain
with the spec), for one and for eight aircraft, bare and wrapped in the training transforms."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs import Compose, RewardSum, TransformedEnv
from torchrl.envs.utils import check_env_specs

from harv_torchrl.envs import TERM_NAMES
from harv_torchrl.envs.seed import PRO_SPIN_SURFACES, SEED_ALTITUDE_FT
from harv_torchrl.transforms import observation_norm, reward_transforms


@pytest.mark.parametrize("num_envs", [1, 8])
def test_spin_env_rollouts_match_declared_specs(spin_env_factory, num_envs):
    env = spin_env_factory(num_envs, seed=0)
    check_env_specs(env, seed=0)

    td = env.reset()
    assert td.batch_size == torch.Size([num_envs])
    assert set(td["reward_terms"].keys()) == set(TERM_NAMES)
    # observation = [V, alpha, beta, p, q, r, mu, gamma] of the flight outputs + the target
    flight = torch.cat(
        [td["flight", k] for k in ("V", "alpha", "beta", "p", "q", "r", "mu", "gamma")], -1
    )
    torch.testing.assert_close(td["observation"], torch.cat((flight, td["target"]), -1))
    # the critic's input adds altitude and the recovered latch to the observation
    torch.testing.assert_close(
        td["privileged"],
        torch.cat((td["observation"], td["flight", "h"], td["recovered"].float()), -1),
    )
    # handover after the pro-spin hold: stabilator still at -25 deg, well below the 15,000 ft s0
    expected = torch.tensor(PRO_SPIN_SURFACES).expand(num_envs, 3)
    torch.testing.assert_close(td["surfaces"], expected)
    assert (td["flight", "h"] < SEED_ALTITUDE_FT - 3_000).all()
    assert not td["done"].any()


@pytest.mark.filterwarnings("ignore:Support of VecNormV2")
def test_transformed_training_env_matches_declared_specs(spin_env_factory):
    env = TransformedEnv(
        spin_env_factory(8, seed=1),
        Compose(reward_transforms("pbrs_smooth"), observation_norm(), RewardSum()),
    )
    check_env_specs(env, seed=0)

    parts = env.observation_spec["reward_parts"]
    assert set(parts.keys()) == {"two_phase", "shaping", "action_rate"}
    assert "episode_reward" in env.observation_spec.keys()

    # The transforms add their parts to the env's own reward (-1000 on failure, else 0).
    roll = env.rollout(3, break_when_any_done=False)
    nxt = roll["next"]
    env_reward = -1000.0 * nxt["terminated"].float()
    total = (
        env_reward
        + nxt["reward_parts", "two_phase"]
        + nxt["reward_parts", "shaping"]
        + nxt["reward_parts", "action_rate"]
    )
    torch.testing.assert_close(nxt["reward"], total)
    torch.testing.assert_close(nxt["episode_reward"][:, -1], nxt["reward"].sum(1))
