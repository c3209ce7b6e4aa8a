"""Worked examples of the paper's two-phase reward (section IV-A) and the action-rate penalty.

Phase 1 while the rate indicator is at or above 0.17 rad/s:
    r1 = -|w|^2 - w_p1 (|pq| + |qr| + |pr|)
phase 2 below it:
    r2 = -e_a^2 - w_p21 e_a q - w_p22 (|w|^2 + |pq| + |qr| + |pr|)
         + 5 [|e_a| < 0.017] + 3 [|e_b| < 0.017] + 3 [|e_mu| < 0.017] - w_u sum (u_i/u_max_i)^2
with w_p1 = 0.3, w_p21 = 0.3, w_p22 = 0.05, w_u = 1. Each transform adds its part to
``"reward"`` and records it under ``("reward_parts", name)``.
"""

from __future__ import annotations

import re

import pytest
import torch
from torchrl.envs.transforms import Compose

from harv_torchrl.transforms import (
    ActionRatePenalty,
    PotentialShaping,
    TwoPhaseReward,
    reward_transforms,
)

from ._transitions import transition

# Phase 1: |w| = 0.5 rad/s; |w|^2 = 0.25; coupling 0.1.
SPIN = dict(
    rate_norm=0.5,
    rate_max=0.4,
    rate_sq=0.25,
    coupling=0.1,
    alpha_err=0.2,
    beta_err=0.1,
    mu_err=0.3,
    alpha_err_q=0.2 * 0.3,
)
# Phase 2: |w| = 0.1; |w|^2 = 0.01; coupling 0.002; e_a = e_b = e_mu = 0.05 (no bonus); q = 0.02.
CALM = dict(
    rate_norm=0.1,
    rate_max=0.08,
    rate_sq=0.01,
    coupling=0.002,
    alpha_err=0.05,
    beta_err=0.05,
    mu_err=0.05,
    alpha_err_q=0.05 * 0.02,
)
# r2(CALM) = -0.05^2 - 0.3 * 0.001 - 0.05 * (0.01 + 0.002) = -0.0025 - 0.0003 - 0.0006
CALM_R2 = -0.0034


def two_phase(next_terms, transform=None, **kw):
    td = transition(next_terms, **kw)
    (transform or TwoPhaseReward())(td)
    return td["next"]


def test_phase1_penalises_rate_and_coupling():
    nxt = two_phase(SPIN)
    # r1 = -0.25 - 0.3 * 0.1 = -0.28
    assert nxt["reward_parts", "two_phase"].item() == pytest.approx(-0.28)
    assert nxt["reward"].item() == pytest.approx(-0.28)  # added to the env's 0


def test_phase1_pays_no_bonus_or_action_penalty_unless_asked():
    tight = SPIN | dict(
        alpha_err=0.001, alpha_err_q=0.0003, beta_err=0.0, mu_err=0.0, action_energy=0.5
    )
    assert two_phase(tight)["reward"].item() == pytest.approx(-0.28)
    # bonus_in_phase1: -0.28 + 5 + 3 + 3 - 0.5 = 10.22
    both = TwoPhaseReward(bonus_in_phase1=True)
    assert two_phase(tight, both)["reward"].item() == pytest.approx(10.22)


def test_bonus_after_recovery_pays_the_bonuses_only_once_latched():
    on_target = CALM | dict(
        alpha_err=0.0, alpha_err_q=0.0, beta_err=0.0, mu_err=0.0, action_energy=0.5
    )
    # r2 = -0.05 * (0.01 + 0.002) = -0.0006; bonuses 11; action -0.5
    assert two_phase(on_target)["reward"].item() == pytest.approx(10.4994)
    gated = TwoPhaseReward(bonus_after_recovery=True)
    for latched, expected in ((False, -0.5006), (True, 10.4994)):
        td = transition(on_target, batch=1)
        td["next"].set("recovered", torch.tensor([[latched]]))
        gated(td)
        assert td["next", "reward"].item() == pytest.approx(expected)


def test_tracking_after_recovery_gates_the_tracking_terms_and_the_bonuses():
    # CALM's tracking part: -0.05^2 - 0.3 * 0.001 (w_alpha 1, w_beta = w_mu = 0); rates -0.0006
    gated = TwoPhaseReward(tracking_after_recovery=True)
    on_target = CALM | dict(alpha_err=0.0, alpha_err_q=0.0, beta_err=0.0, mu_err=0.0)
    for terms, latched, expected in (
        (CALM, False, -0.0006),
        (CALM, True, CALM_R2),
        (on_target, False, -0.0006),
        (on_target, True, 10.9994),
    ):
        td = transition(terms, batch=1)
        td["next"].set("recovered", torch.tensor([[latched]]))
        gated(td)
        assert td["next", "reward"].item() == pytest.approx(expected), (terms, latched)


def test_phase2_penalises_tracking_error_rate_and_coupling():
    assert two_phase(CALM)["reward"].item() == pytest.approx(CALM_R2)


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        # e_a = 0.01, e_a q = 0.0002: -0.0001 - 0.3 * 0.0002 - 0.0006 + 5 = 4.99924
        (dict(alpha_err=0.01, alpha_err_q=0.01 * 0.02), 4.99924),
        (dict(beta_err=0.01), CALM_R2 + 3),  # 2.9966
        (dict(beta_err=-0.0169), CALM_R2 + 3),  # |e_b| counts, both signs
        (dict(mu_err=0.016), CALM_R2 + 3),  # 2.9966
        (dict(beta_err=0.0171), CALM_R2),  # just outside 0.017: no bonus
        (dict(mu_err=-0.0171), CALM_R2),
        # all three: -0.0001 - 0.00006 - 0.0006 + 5 + 3 + 3 = 10.99924
        (dict(alpha_err=0.01, alpha_err_q=0.0002, beta_err=0.0, mu_err=0.0), 10.99924),
    ],
    ids=["alpha+5", "beta+3", "beta_negative+3", "mu+3", "beta_outside", "mu_outside", "all"],
)
def test_phase2_bonus_below_0017_rad(change, expected):
    assert two_phase(CALM | change)["reward"].item() == pytest.approx(expected, abs=1e-6)


@pytest.mark.parametrize(("w_action", "expected"), [(1.0, CALM_R2 - 0.6), (0.5, CALM_R2 - 0.3)])
def test_phase2_action_energy_penalty(w_action, expected):
    # -w_u * action_energy with action_energy = sum (u_i/u_max_i)^2 = 0.6
    nxt = two_phase(CALM | dict(action_energy=0.6), TwoPhaseReward(w_action=w_action))
    assert nxt["reward"].item() == pytest.approx(expected)


def test_phase2_tracking_weights_scale_the_quadratic_errors():
    # w_alpha = 10: -10 * 0.0025 instead of -0.0025; w_beta = 4, w_mu = 2 add -4 * 0.0025 and
    # -2 * 0.0025: CALM_R2 - 9 * 0.0025 - 0.01 - 0.005 = -0.0409
    reward = TwoPhaseReward(w_alpha=10.0, w_beta=4.0, w_mu=2.0)
    assert two_phase(CALM, reward)["reward"].item() == pytest.approx(-0.0409)
    # phase 1 is unchanged by them
    assert two_phase(SPIN, reward)["reward"].item() == pytest.approx(-0.28)


def test_phase_switches_below_threshold_exactly_at_0p17():
    # float64 so 0.17 is the threshold itself; |w|^2 = 0.0289, coupling 0.01.
    at = dict(
        rate_norm=0.17,
        rate_sq=0.0289,
        coupling=0.01,
        alpha_err=0.05,
        alpha_err_q=0.001,
        beta_err=0.05,
        mu_err=0.05,
    )
    below = at | dict(rate_norm=0.1699)
    # at 0.17, phase 1: -0.0289 - 0.3 * 0.01 = -0.0319
    assert two_phase(at, dtype=torch.float64)["reward"].item() == pytest.approx(-0.0319)
    # below, phase 2: -0.0025 - 0.0003 - 0.05 * 0.0389 = -0.004745
    assert two_phase(below, dtype=torch.float64)["reward"].item() == pytest.approx(-0.004745)


def test_rate_max_indicator_option():
    # w = (0.15, 0.1, 0.1): |w|^2 = 0.0425, |w| = 0.206 (phase 1), max|w_i| = 0.15 (phase 2);
    # coupling = 0.015 + 0.01 + 0.015 = 0.04; e_a = 0.1, q = 0.1.
    state = dict(
        rate_sq=0.0425,
        rate_norm=0.0425**0.5,
        rate_max=0.15,
        coupling=0.04,
        alpha_err=0.1,
        alpha_err_q=0.01,
        beta_err=0.05,
        mu_err=0.05,
    )
    # by the norm, phase 1: -0.0425 - 0.3 * 0.04 = -0.0545
    assert two_phase(state)["reward"].item() == pytest.approx(-0.0545)
    # by the largest rate, phase 2: -0.01 - 0.3 * 0.01 - 0.05 * 0.0825 = -0.017125
    by_max = TwoPhaseReward(indicator="rate_max")
    assert two_phase(state, by_max)["reward"].item() == pytest.approx(-0.017125)


def test_action_rate_penalty():
    # -weight * sum ((a_i - a_prev_i)/u_max_i)^2 = -2 * 0.25
    td = transition(dict(action_rate=0.25))
    ActionRatePenalty(weight=2.0)(td)
    assert td["next", "reward_parts", "action_rate"].item() == pytest.approx(-0.5)
    assert td["next", "reward"].item() == pytest.approx(-0.5)


def test_parts_add_to_the_env_failure_reward():
    # A failing step: env reward -1000, r1(SPIN) = -0.28, action rate -1 * 0.25.
    td = transition(SPIN | dict(action_rate=0.25, failure=1.0), reward=-1000.0, terminated=True)
    Compose(TwoPhaseReward(), ActionRatePenalty())(td)
    assert td["next", "reward"].item() == pytest.approx(-1000.53)
    assert td["next", "reward_parts", "two_phase"].item() == pytest.approx(-0.28)
    assert td["next", "reward_parts", "action_rate"].item() == pytest.approx(-0.25)


def test_batched_rows_are_rewarded_independently():
    rows = [SPIN, CALM, CALM | dict(beta_err=0.01)]
    batched = {k: [r[k] for r in rows] for k in SPIN}
    nxt = two_phase(batched, batch=3)
    torch.testing.assert_close(nxt["reward"].flatten(), torch.tensor([-0.28, CALM_R2, CALM_R2 + 3]))


def test_named_reward_configurations():
    assert [type(t) for t in reward_transforms("two_phase")] == [TwoPhaseReward]
    pbrs = reward_transforms("pbrs", gamma=0.9)
    assert [type(t) for t in pbrs] == [TwoPhaseReward, PotentialShaping]
    assert pbrs[1].gamma == 0.9
    smooth = reward_transforms("pbrs_smooth", two_phase={"w_p1": 0.5}, action_rate={"weight": 0.1})
    assert [type(t) for t in smooth] == [TwoPhaseReward, PotentialShaping, ActionRatePenalty]
    assert smooth[0].w_p1 == 0.5 and smooth[2].weight == 0.1


@pytest.mark.parametrize(
    ("build", "named"),
    [
        (lambda: reward_transforms("shaped"), "'shaped'"),
        (lambda: TwoPhaseReward(indicator="rate_l1"), "indicator='rate_l1'"),
        (lambda: TwoPhaseReward(threshold=0.0), "threshold must be > 0 rad/s, got 0.0"),
        (lambda: PotentialShaping(gamma=1.5), "gamma must be in (0, 1], got 1.5"),
        (lambda: PotentialShaping(terminal_potential="none"), "terminal_potential='none'"),
        (lambda: ActionRatePenalty(weight=-1.0), "weight must be >= 0, got -1.0"),
        (lambda: TwoPhaseReward(w_mu=-2.0), "w_mu must be >= 0, got -2.0"),
    ],
)
def test_bad_hyperparameters_are_rejected_by_name(build, named):
    with pytest.raises(ValueError, match=re.escape(named)):
        build()
