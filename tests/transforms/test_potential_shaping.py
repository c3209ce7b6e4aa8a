"""Contracts of potential-based shaping F = Gamma * sigma(s') - sigma(s), with
sigma = -e_a^2 - w_p21 |w|^2 (w_p21 = 0.3) and sigma(s') = 0 when s' is terminal.

Ng, Harada & Russell (1999): the discounted sum of F over an episode telescopes to
Gamma^T sigma(s_T) - sigma(s_0), a constant given the start and end states, so shaping cannot
change which of two trajectories with the same endpoints is better.
"""

from __future__ import annotations

import pytest
import torch
from torchrl.envs import TransformedEnv

from harv_torchrl.dynamics import DEG
from harv_torchrl.envs import HarvSpinEnv, Termination, UpsetDistribution
from harv_torchrl.transforms import PotentialShaping, TwoPhaseReward

from ._transitions import transition

W_P21 = 0.3

# s: e_a = 0.2, |w|^2 = 1.0 -> sigma = -0.04 - 0.3 = -0.34
# s': e_a = 0.1, |w|^2 = 0.5 -> sigma' = -0.01 - 0.15 = -0.16
S = dict(alpha_err=0.2, rate_sq=1.0)
S_NEXT = dict(alpha_err=0.1, rate_sq=0.5)


def sigma(terms) -> torch.Tensor:
    """The potential from reward terms, in float64."""
    return -(terms["alpha_err"].double() ** 2) - W_P21 * terms["rate_sq"].double()


def shaping(transform, **kw) -> float:
    td = transition(S_NEXT, S, **kw)
    transform(td)
    return td["next", "reward_parts", "shaping"].item()


def test_shaping_is_discounted_potential_difference():
    # 0.99 * -0.16 - (-0.34) = -0.1584 + 0.34 = 0.1816
    assert shaping(PotentialShaping(gamma=0.99)) == pytest.approx(0.1816)


def test_scale_multiplies_the_potential_and_the_shaping_term():
    # scale 10: 0.99 * (10 * -0.16) - 10 * (-0.34) = -1.584 + 3.4 = 1.816
    assert shaping(PotentialShaping(gamma=0.99, scale=10.0)) == pytest.approx(1.816)
    with pytest.raises(ValueError, match="scale must be > 0, got 0"):
        PotentialShaping(scale=0)


def test_beta_and_mu_weights_extend_the_potential():
    # sigma = -e_a^2 - 0.3 |w|^2 - 2 e_b^2 - 1 e_mu^2
    # s : e_b = 0.1, e_mu = 0.2 -> -0.34 - 0.02 - 0.04 = -0.40
    # s': e_b = 0.0, e_mu = 0.1 -> -0.16 - 0.00 - 0.01 = -0.17
    # 0.99 * -0.17 - (-0.40) = -0.1683 + 0.40 = 0.2317
    td = transition(S_NEXT | dict(mu_err=0.1), S | dict(beta_err=0.1, mu_err=0.2))
    PotentialShaping(gamma=0.99, w_beta=2.0, w_mu=1.0)(td)
    assert td["next", "reward_parts", "shaping"].item() == pytest.approx(0.2317)


def test_terminal_step_uses_zero_potential():
    # s' terminal: 0.99 * 0 - (-0.34) = 0.34; with terminal_potential="last" sigma(s') is kept.
    assert shaping(PotentialShaping(gamma=0.99), terminated=True) == pytest.approx(0.34)
    last = PotentialShaping(gamma=0.99, terminal_potential="last")
    assert shaping(last, terminated=True) == pytest.approx(0.1816)


def point(**state) -> UpsetDistribution:
    base = (
        dict(V=300.0, alpha=10 * DEG, beta=0.0, p=0.5, q=0.1, r=-0.4, mu=0.0, gamma=0.0, h=10_000.0)
        | state
    )
    return UpsetDistribution(**{k: (v, v) for k, v in base.items()})


@pytest.mark.parametrize(
    ("upsets", "max_seconds", "ending"),
    [
        # 40 ft up descending at 150 ft/s: hits the ground after about 0.27 s (6 steps)
        (point(h=40.0, gamma=-30 * DEG), 10.0, Termination.GROUND),
        (point(), 0.3, Termination.NONE),  # truncated after 6 steps: sigma(s_T) is kept
    ],
    ids=["terminated", "truncated"],
)
def test_episode_shaping_telescopes_to_endpoint_potentials(upsets, max_seconds, ending):
    gamma = 0.9
    env = TransformedEnv(
        HarvSpinEnv(
            num_envs=1,
            reset_mode="upset",
            upsets=upsets,
            target_alpha=0.3,
            max_seconds=max_seconds,
            seed=0,
        ),
        PotentialShaping(gamma=gamma),
    )
    roll = env.rollout(50, policy=lambda td: td.set("action", torch.zeros(1, 3)))[0]
    T = roll.shape[0]
    assert roll["next", "done"][-1].item()
    assert Termination(roll["next", "termination_reason"][-1].item()) is ending
    assert (roll["reward_parts", "shaping"][0] == 0).all()  # reset records no shaping

    s_t, s_next = sigma(roll["reward_terms"]), sigma(roll["next", "reward_terms"])
    terminated = roll["next", "terminated"]
    s_next = torch.where(terminated, torch.zeros_like(s_next), s_next)
    F = roll["next", "reward_parts", "shaping"].double()
    # step by step: F_t = Gamma sigma_{t+1} - sigma_t, with sigma_T = 0 if s_T is terminal
    torch.testing.assert_close(F, gamma * s_next - s_t, rtol=1e-5, atol=1e-6)
    # over the episode: sum_t Gamma^t F_t = Gamma^T sigma_T - sigma_0
    discount = gamma ** torch.arange(T, dtype=torch.float64).unsqueeze(-1)
    assert (discount * F).sum().item() == pytest.approx(
        gamma**T * s_next[-1].item() - s_t[0].item(), rel=1e-5
    )


def test_shaping_keeps_the_order_of_trajectories_with_the_same_endpoints():
    # Two 3-step trajectories s0 -> . -> . -> s3 in phase 1 (r = -|w|^2, no coupling), Gamma 0.9.
    # Shaped return = unshaped return + (Gamma^3 sigma(s3) - sigma(s0)), the same constant for
    # both because they share s0, s3 and the length: the order cannot change. (With different end
    # states the constants differ by Gamma^3 (sigma_A(s3) - sigma_B(s3)) and the order could.)
    gamma = 0.9

    def state(rate_sq, alpha_err):
        return dict(rate_sq=rate_sq, rate_norm=rate_sq**0.5, alpha_err=alpha_err)

    s0, s3 = state(1.0, 0.5), state(0.04, 0.1)  # sigma: -0.55 and -0.022
    paths = {
        "A": [s0, state(0.5, 0.4), state(0.25, 0.2), s3],
        "B": [s0, state(0.8, 0.0), state(0.6, 0.0), s3],
    }  # B passes higher potentials
    returns = {}
    for name, path in paths.items():
        cols = [{k: [p[k] for p in states] for k in s0} for states in (path[:-1], path[1:])]
        td = transition(cols[1], cols[0], batch=3, dtype=torch.float64)
        TwoPhaseReward()(td)
        PotentialShaping(gamma=gamma)(td)
        disc = gamma ** torch.arange(3, dtype=torch.float64)
        r = td["next", "reward_parts", "two_phase"].flatten()
        f = td["next", "reward_parts", "shaping"].flatten()
        returns[name] = ((disc * r).sum().item(), (disc * (r + f)).sum().item())

    # G_A = -0.5 - 0.9 * 0.25 - 0.81 * 0.04 = -0.7574; G_B = -0.8 - 0.9 * 0.6 - 0.0324 = -1.3724
    assert returns["A"][0] == pytest.approx(-0.7574)
    assert returns["B"][0] == pytest.approx(-1.3724)
    # the shared constant: 0.729 * -0.022 + 0.55 = 0.533962
    for unshaped, shaped in returns.values():
        assert shaped - unshaped == pytest.approx(0.533962)
    assert returns["A"][1] > returns["B"][1]  # same order as unshaped: A better
