"""Gradient contracts: a rollout of the transformed env is differentiable end to end, so the
return of 50 steps has a finite, non-zero gradient with respect to the first action, and that
gradient is the true derivative (it matches a central finite difference in float64).

Rollouts use ``control_period = dt = 0.01`` s (one RK4 step per action) to keep the backward pass
through 50 steps cheap; the start is a moderately rolling and yawing aircraft that stays inside
the envelope for the 0.5 s of flight, so no termination cuts the dependence.
"""

from __future__ import annotations

import pytest
import torch
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import step_mdp

from harv_torchrl.dynamics import DEG
from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.transforms import reward_transforms

from ._states import at_state

STEPS = 50


def two_phase_env(dtype: torch.dtype) -> TransformedEnv:
    base = HarvSpinEnv(
        num_envs=1,
        reset_mode="upset",
        control_period=0.01,
        target_alpha=0.3,
        upsets=at_state(alpha=20 * DEG, p=0.3, r=0.2),
        dtype=dtype,
        seed=0,
    )
    return TransformedEnv(base, reward_transforms("two_phase"))


def rollout_rewards(env: TransformedEnv, a0: torch.Tensor) -> list[torch.Tensor]:
    """Rewards of ``STEPS`` steps: ``a0`` first, then a fixed command."""
    later = torch.tensor([[-5 * DEG, 0.02, -0.02]], dtype=a0.dtype)
    td = env.reset()
    rewards = []
    for k in range(STEPS):
        td["action"] = a0 if k == 0 else later
        td = env.step(td)
        assert not td["next", "done"].any()
        rewards.append(td["next", "reward"].sum())
        td = step_mdp(td)
    return rewards


def test_first_action_gradient_of_50_step_return_is_finite_and_nonzero():
    env = two_phase_env(torch.float32)
    a0 = torch.tensor([[-2 * DEG, 0.05, 0.05]], requires_grad=True)
    rewards = rollout_rewards(env, a0)
    (g_last,) = torch.autograd.grad(rewards[-1], a0, retain_graph=True)
    (g_total,) = torch.autograd.grad(torch.stack(rewards).sum(), a0)
    assert torch.isfinite(g_total).all() and g_total.abs().sum() > 0
    # the last reward alone still depends on the first action: gradients cross all 50 steps
    assert torch.isfinite(g_last).all() and g_last.abs().sum() > 0


def test_first_action_gradient_matches_central_difference_in_float64():
    env = two_phase_env(torch.float64)
    a0 = torch.tensor([[-2 * DEG, 0.05, 0.05]], dtype=torch.float64, requires_grad=True)
    (grad,) = torch.autograd.grad(torch.stack(rollout_rewards(env, a0)).sum(), a0)
    v = torch.tensor([[1.0, 0.5, -0.3]], dtype=torch.float64)  # a direction mixing all surfaces
    eps = 1e-6
    with torch.no_grad():
        plus = torch.stack(rollout_rewards(env, a0 + eps * v)).sum()
        minus = torch.stack(rollout_rewards(env, a0 - eps * v)).sum()
    fd = (plus - minus) / (2 * eps)
    assert (grad * v).sum().item() == pytest.approx(fd.item(), rel=1e-5)
