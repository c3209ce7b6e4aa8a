"""The paper's reward (section IV-A) as TorchRL transforms over the env's named reward terms.

Each transform (a :class:`~.reward_term.RewardTerm`) *adds* its part to ``"reward"`` (the env
contributes the failure penalty), so they compose in any order, and writes its part under
``("reward_parts", name)`` for logging:

- :class:`TwoPhaseReward` -- phase 1 while the rate indicator is at or above ``threshold``::

      r1 = -|w|^2 - w_p1 (|pq| + |qr| + |pr|)

  phase 2 below it::

      r2 = -w_alpha e_a^2 - w_p21 e_a q - w_p22 (|w|^2 + |pq| + |qr| + |pr|)
           + 5 [|e_a| < 0.017] + 3 [|e_b| < 0.017] + 3 [|e_mu| < 0.017] - w_u sum_i (u_i/u_max_i)^2
           - w_beta e_b^2 - w_mu e_mu^2

  (paper: w_alpha = 1, w_beta = w_mu = 0).

- :class:`PotentialShaping` -- ``Gamma * sigma(s') - sigma(s)`` with
  ``sigma = -e_a^2 - w_p21 |w|^2`` (Ng, Harada & Russell 1999), Gamma the PPO discount.
- :class:`ActionRatePenalty` -- ``-w * sum_i ((a_i - a_prev_i)/u_max_i)^2``, the paper's proposed
  fix for chattering (section V).
- :class:`AltitudePenalty` -- ``-w * max(sink_rate, 0)`` until the recovered latch (beyond the
  paper, whose reward never sees altitude): summed over a recovery it is ``w / control_period``
  times the altitude lost before recovery, the benchmark's figure of merit. Unlike a potential
  on altitude (which, being potential-based, could not change what the optimal policy trades
  away), it is a real cost, so it does change the task: it prices altitude against the rate and
  tracking terms.

Choices where the paper is ambiguous (each configurable):

- *Rate indicator*: the paper writes "[p, q, r] > 0.17 rad/s"; we use the 2-norm |w| by default
  (``indicator="rate_norm"``) or the largest component (``"rate_max"``).
- *Bonuses and action penalty* apply in phase 2 only, as the paper's section IV-A reads
  (``bonus_in_phase1=False``). The action term uses surface deflections normalised by each
  surface's largest deflection (so neutral costs nothing and each axis costs at most 1).
  Beyond the paper, ``bonus_after_recovery=True`` pays the three bonuses only once the
  benchmark's recovered latch is set, at the end of the condition's 2-s hold: before it
  (the hold included) the reward no longer pays for holding alpha_d, beta_d or mu_d to 1 deg
  while the aircraft is still on its way to the recovered condition.
  ``tracking_after_recovery=True`` gates the bonuses and phase 2's tracking terms (``w_alpha``,
  ``w_p21``, ``w_beta``, ``w_mu``) alike: before the latch phase 2 pays for the rates and the
  action energy (``w_action``) alone (with the altitude cost and the shaping potential beside
  it), so nothing pays for flying alpha_d on the way, e.g. for not unloading to roll the wings
  level.
- *Terminal potential*: sigma(s') is taken as 0 when s' is terminal (``terminal_potential="zero"``),
  which keeps the optimal policy of the episodic task unchanged; at truncation sigma(s') is kept,
  since the flight would go on. ``"last"`` uses sigma(s') everywhere.
"""

from __future__ import annotations

from typing import Literal

import torch
from tensordict import TensorDictBase

from .reward_term import RewardTerm, Transition, _term


class TwoPhaseReward(RewardTerm):
    """The paper's two-phase reward (module docstring); weights are the paper's defaults."""

    part_name = "two_phase"

    def __init__(
        self,
        *,
        w_p1: float = 0.3,
        w_p21: float = 0.3,
        w_p22: float = 0.05,
        threshold: float = 0.17,
        indicator: Literal["rate_norm", "rate_max"] = "rate_norm",
        bonus_tol: float = 0.017,
        bonus_alpha: float = 5.0,
        bonus_beta: float = 3.0,
        bonus_mu: float = 3.0,
        w_action: float = 1.0,
        bonus_in_phase1: bool = False,
        bonus_after_recovery: bool = False,
        tracking_after_recovery: bool = False,
        w_alpha: float = 1.0,
        w_beta: float = 0.0,
        w_mu: float = 0.0,
    ) -> None:
        if indicator not in ("rate_norm", "rate_max"):
            raise ValueError(f"indicator={indicator!r} is not one of ('rate_norm', 'rate_max')")
        if threshold <= 0:
            raise ValueError(f"threshold must be > 0 rad/s, got {threshold}")
        names = (
            "rate_sq",
            "coupling",
            "alpha_err",
            "beta_err",
            "mu_err",
            "alpha_err_q",
            "action_energy",
            indicator,
        )
        super().__init__([_term(n) for n in names])
        self.w_p1, self.w_p21, self.w_p22 = w_p1, w_p21, w_p22
        self.threshold, self.indicator, self.bonus_tol = threshold, indicator, bonus_tol
        self.bonus_alpha, self.bonus_beta, self.bonus_mu = bonus_alpha, bonus_beta, bonus_mu
        self.w_action, self.bonus_in_phase1 = w_action, bonus_in_phase1
        self.bonus_after_recovery = bonus_after_recovery
        self.tracking_after_recovery = tracking_after_recovery
        for name, w in (("w_alpha", w_alpha), ("w_beta", w_beta), ("w_mu", w_mu)):
            if w < 0:
                raise ValueError(f"{name} must be >= 0, got {w}")
        self.w_alpha, self.w_beta, self.w_mu = w_alpha, w_beta, w_mu

    def _phases(self, t, xp):
        """``(r1, r2, extra)`` from the reward terms ``t`` of s'; ``t["recovered"]`` gates the
        bonuses (``bonus_after_recovery``) and the tracking terms too
        (``tracking_after_recovery``), through the namespace ``xp``."""
        e_a, e_b, e_mu = t["alpha_err"], t["beta_err"], t["mu_err"]
        r1 = -t["rate_sq"] - self.w_p1 * t["coupling"]
        tracking = (
            self.w_alpha * e_a**2
            + self.w_p21 * t["alpha_err_q"]
            + self.w_beta * e_b**2
            + self.w_mu * e_mu**2
        )
        tol = self.bonus_tol
        bonus = (
            self.bonus_alpha * (abs(e_a) < tol)
            + self.bonus_beta * (abs(e_b) < tol)
            + self.bonus_mu * (abs(e_mu) < tol)
        )
        if self.tracking_after_recovery:
            tracking = xp.where(t["recovered"], tracking, xp.zeros_like(tracking))
        if self.bonus_after_recovery or self.tracking_after_recovery:
            bonus = xp.where(t["recovered"], bonus, xp.zeros_like(bonus))
        r2 = -tracking - self.w_p22 * (t["rate_sq"] + t["coupling"])
        return r1, r2, bonus - self.w_action * t["action_energy"]

    def reward(self, xp, before, after):
        r1, r2, extra = self._phases(after, xp)
        phase2 = after[self.indicator] < self.threshold
        if self.bonus_in_phase1:
            return xp.where(phase2, r2, r1) + extra
        return xp.where(phase2, r2 + extra, r1)


class PotentialShaping(RewardTerm):
    """``Gamma * sigma(s') - sigma(s)``, ``sigma = -e_a^2 - w_p21 |w|^2`` (module docstring).

    ``scale`` multiplies the potential (paper: 1); ``w_beta`` and ``w_mu`` add
    ``-w_beta e_b^2 - w_mu e_mu^2`` to it (paper: 0 -- its reward rewards sideslip and bank only
    through the 1-deg bonuses). Any potential leaves the optimal policy unchanged (Ng et al.
    1999, Theorem 1), so these tune how strongly the shaping guides learning toward the targets
    without changing the task.

    Needs s and s': on a live env it reads ``reward_terms`` of the root (s) and ``next`` (s');
    on collected data use :meth:`forward` on transitions.
    """

    part_name = "shaping"

    def __init__(
        self,
        *,
        gamma: float = 0.99,
        w_p21: float = 0.3,
        terminal_potential: Literal["zero", "last"] = "zero",
        scale: float = 1.0,
        w_beta: float = 0.0,
        w_mu: float = 0.0,
    ) -> None:
        if not 0.0 < gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {gamma}")
        if terminal_potential not in ("zero", "last"):
            raise ValueError(
                f"terminal_potential={terminal_potential!r} is not one of ('zero', 'last')"
            )
        if scale <= 0:
            raise ValueError(f"scale must be > 0, got {scale}")
        super().__init__([_term("alpha_err"), _term("rate_sq"), _term("beta_err"), _term("mu_err")])
        self.gamma, self.w_p21, self.terminal_potential = gamma, w_p21, terminal_potential
        self.scale, self.w_beta, self.w_mu = scale, w_beta, w_mu

    def potential(self, td: TensorDictBase) -> torch.Tensor:
        """``scale * sigma`` of the state whose reward terms ``td`` holds, ``(..., 1)``."""
        return self._sigma(Transition(td))

    def _sigma(self, terms):
        """``scale * sigma`` of the state whose reward terms ``terms`` maps by name."""
        sigma = -(terms["alpha_err"] ** 2) - self.w_p21 * terms["rate_sq"]
        if self.w_beta:
            sigma = sigma - self.w_beta * terms["beta_err"] ** 2
        if self.w_mu:
            sigma = sigma - self.w_mu * terms["mu_err"] ** 2
        return self.scale * sigma

    def reward(self, xp, before, after):
        if before is None:
            raise RuntimeError(
                "PotentialShaping needs the transition's state s: call it on a "
                "tensordict with a 'next' entry (forward) or inside an env"
            )
        sigma_next = self._sigma(after)
        if self.terminal_potential == "zero":
            sigma_next = xp.where(after["terminated"], xp.zeros_like(sigma_next), sigma_next)
        return self.gamma * sigma_next - self._sigma(before)


class ActionRatePenalty(RewardTerm):
    """``-weight * sum_i ((a_i - a_prev_i) / u_max_i)^2`` (paper section V's proposed fix)."""

    part_name = "action_rate"

    def __init__(self, *, weight: float = 1.0) -> None:
        if weight < 0:
            raise ValueError(f"weight must be >= 0, got {weight}")
        super().__init__([_term("action_rate")])
        self.weight = weight

    def reward(self, xp, before, after):
        return -self.weight * after["action_rate"]


class AltitudePenalty(RewardTerm):
    """``-weight * max(sink_rate, 0)`` (sink rate in ft/s, the env's ``sink_rate`` term) on every
    step before the recovered latch (``until_recovered``; after it the idle glide is free, as the
    benchmark measures altitude lost only up to recovery) or on every step.

    With ``scale_ft`` = c the cost is relative instead: the step from altitude lost L to L'
    (``"altitude_loss"``, clamped at 0) costs ``weight * (log(1 + L'/c) - log(1 + L/c))``, which
    sums over a recovery to ``weight * log(1 + L_recovered / c)``. Losing 10 % more then costs
    about as much in a 600-ft departure as in a 4,000-ft spin (1.4 times as much in the spin at
    c = 300 ft; the benchmark compares medians per scenario), where the linear cost charges the
    spin 6.7 times more and lets the long spins dominate every batch.

    ``measured_to`` (relative cost only) says where L stops: ``"latch"`` (or ``None``), at the
    recovered latch (with ``until_recovered=False``: never), which is set only once the
    condition has held for its 2 s, so L_recovered includes the hold (on the bounded held-out
    departures a median 0.55x the altitude lost again);
    ``"entry"``, where the held condition began (the env's ``"altitude_loss_entry"``), so the
    sum is ``weight * log(1 + altitude lost / c)`` with the benchmark's altitude lost. While the
    condition holds L stays at its entry; a break before the latch charges the altitude lost
    since then at once."""

    part_name = "altitude"

    def __init__(
        self,
        *,
        weight: float = 0.005,
        until_recovered: bool = True,
        scale_ft: float | None = None,
        measured_to: Literal["latch", "entry"] | None = "latch",
        name: str = "altitude",
    ) -> None:
        if not weight >= 0:
            raise ValueError(f"altitude weight must be >= 0, got {weight}")
        if scale_ft is not None and not scale_ft > 0:
            raise ValueError(
                f"altitude scale_ft must be > 0 (or null for the linear cost), got {scale_ft}"
            )
        measured_to = "latch" if measured_to is None else measured_to  # a config's null
        if measured_to not in ("latch", "entry"):
            raise ValueError(
                f"altitude measured_to={measured_to!r} is not one of ('latch', 'entry')"
            )
        if measured_to == "entry" and scale_ft is None:
            raise ValueError(
                "altitude measured_to='entry' needs scale_ft (the relative cost); the linear "
                "cost charges the sink rate of every step before the latch"
            )
        super().__init__([_term("sink_rate")])
        self.weight, self.until_recovered, self.scale_ft = weight, until_recovered, scale_ft
        self.measured_to = measured_to
        self.part_name = name  # ("reward_parts", name): two of them (linear + relative) can stack

    def reward(self, xp, before, after):
        if self.scale_ft is None:
            cost = xp.clamp_min(after["sink_rate"], 0.0)
        else:
            if before is None:
                raise RuntimeError(
                    "AltitudePenalty(scale_ft=...) needs the transition's state "
                    "s: call it inside an env"
                )
            c = self.scale_ft
            key = "altitude_loss_entry" if self.measured_to == "entry" else "altitude_loss"
            lost = xp.clamp_min(after[key], 0.0)
            prev = xp.clamp_min(before[key], 0.0)
            cost = xp.log1p(lost / c) - xp.log1p(prev / c)
        if self.until_recovered:
            cost = xp.where(after["recovered"], xp.zeros_like(cost), cost)
        return -self.weight * cost
