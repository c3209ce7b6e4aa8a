"""Family C: the env's action contract. A float64 action into a float32 ``HarvSpinEnv`` is cast
(no output promoted, the observation in its spec on later steps); the Gymnasium twin clips every
action that is not NaN (1e39, finite in float64 but inf in float32, and +/-inf) on both paths and
refuses only NaN."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchrl.envs.utils import step_mdp

from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.envs.gym_env import HarvSpinGymEnv


def test_a_float64_action_is_cast_and_the_observation_stays_in_its_spec():
    env = HarvSpinEnv(num_envs=2, reset_mode="upset", seed=0)
    td = env.reset()
    for _ in range(3):
        td["action"] = torch.full((2, 3), 0.05, dtype=torch.float64)
        out = env.step(td)
        nxt = out["next"]
        promoted = [k for k, v in nxt.items(True, True) if v.dtype == torch.float64]
        assert promoted == []
        assert out["action"].dtype == torch.float32
        assert env.observation_spec.is_in(nxt.select(*env.observation_spec.keys(True, True)))
        td = step_mdp(out)


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "torchrl"])
def test_the_gym_twin_clips_any_non_nan_action_and_refuses_nan(fast):
    gym_env = HarvSpinGymEnv(fast=fast, reset_mode="upset")
    gym_env.reset(seed=0)
    lo, hi = gym_env.action_space.low, gym_env.action_space.high
    *_, info = gym_env.step(np.array([1e39, -np.inf, np.inf]))
    np.testing.assert_allclose(info["applied_action"], [hi[0], lo[1], hi[2]], rtol=1e-6)
    *_, info = gym_env.step(np.array([-1e39, 1e39, -1e300], dtype=np.float64))
    np.testing.assert_allclose(info["applied_action"], [lo[0], hi[1], lo[2]], rtol=1e-6)
    with pytest.raises(ValueError, match="must not be NaN"):
        gym_env.step(np.array([np.nan, 0.0, 0.0]))


def test_both_gym_paths_apply_the_same_clipped_command():
    applied = []
    for fast in (True, False):
        gym_env = HarvSpinGymEnv(fast=fast, reset_mode="upset")
        gym_env.reset(seed=0)
        *_, info = gym_env.step(np.array([1e39, 0.1, -np.inf]))
        applied.append(np.asarray(info["applied_action"], dtype=np.float64))
    np.testing.assert_allclose(applied[0], applied[1], rtol=1e-6)
