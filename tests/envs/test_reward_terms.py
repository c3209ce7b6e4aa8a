"""Worked examples of the env's named reward terms (``harv_torchrl.envs.terms.reward_terms``),
the raw ingredients the reward transforms weight."""

from __future__ import annotations

import math

import pytest
import torch

from harv_torchrl.dynamics import DEG
from harv_torchrl.envs import TERM_NAMES
from harv_torchrl.envs.terms import reward_terms

U_MAX = torch.tensor([25 * DEG, 25 * DEG, 30 * DEG])  # largest |deflection| per surface


def test_reward_terms_worked_example():
    omega = torch.tensor([[0.3, -0.1, 0.2]])  # p, q, r rad/s
    target = torch.tensor([[0.3, 0.0, 0.1]])  # alpha_d, beta_d, mu_d
    terms = reward_terms(
        omega,
        alpha=torch.tensor([[0.5]]),
        beta=torch.tensor([[0.02]]),
        mu=torch.tensor([[-3.1]]),
        target=target,
        surfaces=torch.tensor([[-12.5 * DEG, 0.0, 15 * DEG]]),
        action=torch.tensor([[-12.5 * DEG, 5 * DEG, 15 * DEG]]),
        prev_action=torch.tensor([[-12.5 * DEG, 0.0, 0.0]]),
        u_max=U_MAX,
        failure=torch.tensor([[False]]),
    )
    assert set(terms) == set(TERM_NAMES)
    expected = {
        "rate_sq": 0.09 + 0.01 + 0.04,  # 0.14
        "rate_norm": math.sqrt(0.14),
        "rate_max": 0.3,
        "coupling": 0.03 + 0.02 + 0.06,  # |pq| + |qr| + |pr| = 0.11
        "alpha_err": 0.5 - 0.3,
        "beta_err": 0.02,
        "mu_err": -3.1 - 0.1 + 2 * math.pi,  # -3.2 wraps into [-pi, pi): 3.0832
        "alpha_err_q": 0.2 * -0.1,
        "action_energy": 0.5**2 + 0.0 + 0.5**2,  # (-12.5/25)^2 + 0 + (15/30)^2 = 0.5
        "action_rate": 0.0 + (5 / 25) ** 2 + (15 / 30) ** 2,  # 0.04 + 0.25 = 0.29
        "failure": 0.0,
    }
    for name, value in expected.items():
        assert terms[name].shape == (1, 1), name
        assert terms[name].item() == pytest.approx(value, rel=1e-5, abs=1e-6), name
