"""Reward terms, the recovered condition and termination predicates of the spin-recovery task.

Every function is pure and written once over an array namespace ``xp``
(:mod:`harv_torchrl.xp`): batched over the leading dims with ``xp=TORCH`` (the default; shapes
``(..., 1)`` as TorchRL expects for per-env scalars), or on one aircraft's floats with
``xp=SCALAR`` (the single-aircraft fast path). The terms are the raw ingredients of the paper's
reward (section IV-A); how they are weighted is the business of the reward transforms
(:mod:`harv_torchrl.transforms`).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import torch

from ..dynamics import DEG
from ..dynamics.frames import wrap_angle
from ..dynamics.state import OUT, OUT_RATES, TARGET
from ..xp import TORCH

#: Names of the reward terms the env emits under ``("reward_terms", name)``.
TERM_NAMES: tuple[str, ...] = (
    "rate_sq",  # |omega|^2, (rad/s)^2
    "rate_norm",  # |omega|_2, rad/s (the phase indicator by default)
    "rate_max",  # max(|p|, |q|, |r|), rad/s (the alternative phase indicator)
    "coupling",  # |pq| + |qr| + |pr|, (rad/s)^2
    "alpha_err",  # e_alpha = alpha - alpha_d, rad
    "beta_err",  # e_beta = beta - beta_d, rad
    "mu_err",  # e_mu = wrap(mu - mu_d), rad
    "alpha_err_q",  # e_alpha * q, rad^2/s
    "action_energy",  # sum_i (u_i / u_max_i)^2 over the applied surfaces, dimensionless
    "action_rate",  # sum_i ((a_i - a_prev_i) / u_max_i)^2 between control steps
    "failure",  # 1 where the step ended the episode by leaving the envelope
    "sink_rate",  # -dh/dt = -V sin(gamma), ft/s (positive while descending)
)


class Termination(IntEnum):
    """Why a sub-environment's episode ended early (``"termination_reason"``); all are failures
    except ``GROUND`` when ``HarvSpinEnv(ground=...)`` truncates there."""

    NONE = 0
    ALPHA_ENVELOPE = 1  # alpha outside the aero data, [-14, 90] deg
    AIRSPEED = 2  # V outside [v_min, v_max]
    GROUND = 3  # altitude below zero
    NUMERICAL = 4  # the integrated state became non-finite


@dataclass(frozen=True)
class Envelope:
    """Where the model is valid; leaving it terminates the episode (``docs/MODEL.md`` section 2)."""

    alpha_min: float = -14.0 * DEG
    alpha_max: float = 90.0 * DEG
    v_min: float = 60.0  # ft/s; below it the rate non-dimensionalisation is meaningless
    v_max: float = 1_500.0  # ft/s; the paper's observation bound is 2,000
    h_min: float = 0.0  # ft, ground


@dataclass(frozen=True)
class RecoveryCriteria:
    """The recovered condition, which must hold for ``hold_s`` seconds to count."""

    rate: float = 0.17  # rad/s, |omega|_2 (the paper's phase threshold)
    alpha: float = 2.0 * DEG  # |alpha - alpha_d|
    beta: float = 2.0 * DEG  # |beta - beta_d|
    mu: float = 5.0 * DEG  # |wrap(mu - mu_d)|
    hold_s: float = 2.0


def reward_terms(
    omega,
    alpha,
    beta,
    mu,
    target,
    surfaces,
    action,
    prev_action,
    u_max,
    failure,
    sink_rate=None,
    *,
    xp=TORCH,
) -> dict:
    """All :data:`TERM_NAMES`, ``(..., 1)`` tensors (or, with ``xp=SCALAR``, floats of one
    aircraft; :mod:`harv_torchrl.xp`).

    Args: omega ``(..., 3)`` rad/s; alpha, beta, mu ``(..., 1)`` rad; target ``(..., 3)``
    [alpha_d, beta_d, mu_d]; surfaces (applied), action and prev_action (commanded) ``(..., 3)``
    rad; u_max ``(3,)`` the largest deflection magnitude per surface; failure ``(..., 1)`` bool;
    sink_rate ``(..., 1)`` ft/s (zero when not given).
    """
    p, q, r = xp.unbind(omega)
    alpha_d, beta_d, mu_d = xp.unbind(target)  # TARGET order
    e_a = alpha - alpha_d
    rate_sq = xp.sum(omega**2)
    return {
        "rate_sq": rate_sq,
        "rate_norm": xp.sqrt(rate_sq),
        "rate_max": xp.amax(abs(omega)),
        "coupling": abs(p * q) + abs(q * r) + abs(p * r),
        "alpha_err": e_a,
        "beta_err": beta - beta_d,
        "mu_err": xp.wrap_angle(mu - mu_d),
        "alpha_err_q": e_a * q,
        "action_energy": xp.sum((surfaces / u_max) ** 2),
        "action_rate": xp.sum(((action - prev_action) / u_max) ** 2),
        "failure": xp.as_float(failure, alpha),
        "sink_rate": xp.zeros_like(alpha) if sink_rate is None else sink_rate,
    }


def termination(V, alpha, h, finite, envelope: Envelope, *, xp=TORCH):
    """:class:`Termination` code ``(..., 1)`` int64 (an ``int`` with ``xp=SCALAR``); the first
    matching reason wins."""
    reason = xp.zeros_int(V)
    checks = (
        (xp.logical_not(finite), Termination.NUMERICAL),
        ((alpha < envelope.alpha_min) | (alpha > envelope.alpha_max), Termination.ALPHA_ENVELOPE),
        ((V < envelope.v_min) | (V > envelope.v_max), Termination.AIRSPEED),
        (h < envelope.h_min, Termination.GROUND),
    )
    for hit, code in reversed(checks):
        reason = xp.where(hit, int(code), reason)
    return reason


def recovery_margins(rate_norm, alpha_err, beta_err, mu_err, criteria: RecoveryCriteria):
    """The recovered condition's four errors over their :class:`RecoveryCriteria` tolerances:
    |omega|, |alpha - alpha_d|, |beta - beta_d|, |wrap(mu - mu_d)|; the condition holds where
    all four are below 1 (:func:`within`). The one definition: the env's online latch
    (:func:`in_recovered_condition`, on its reward terms) and the offline metrics and optimiser
    (:func:`recovery_errors`, on recorded outputs) both read it."""
    return (
        rate_norm / criteria.rate,
        abs(alpha_err) / criteria.alpha,
        abs(beta_err) / criteria.beta,
        abs(mu_err) / criteria.mu,
    )


def recovery_errors(
    outputs: torch.Tensor, target: torch.Tensor, criteria: RecoveryCriteria = RecoveryCriteria()
) -> torch.Tensor:
    """``(..., T, 4)``: :func:`recovery_margins` of plant outputs ``(..., T, 13)``
    (:data:`~harv_torchrl.dynamics.state.OUTPUTS`) and targets ``(..., 3)``, for the offline
    metrics and the optimiser."""
    tgt = target.unsqueeze(-2)
    a, b, m = OUT["alpha"], OUT["beta"], OUT["mu"]
    ia, ib, im = (TARGET.index(k) for k in ("alpha_d", "beta_d", "mu_d"))
    margins = recovery_margins(
        outputs[..., OUT_RATES].norm(dim=-1),
        outputs[..., a] - tgt[..., ia],
        outputs[..., b] - tgt[..., ib],
        wrap_angle(outputs[..., m] - tgt[..., im]),
        criteria,
    )
    return torch.stack(margins, -1)


def within(margins):
    """The recovered condition from its four :func:`recovery_margins`: all below 1."""
    rate, alpha, beta, mu = margins
    return (rate < 1.0) & (alpha < 1.0) & (beta < 1.0) & (mu < 1.0)


def in_recovered_condition(terms, crit: RecoveryCriteria):
    """``(..., 1)`` bool (a ``bool`` of one aircraft's floats): the recovered condition of a
    state's reward terms (:func:`within` its :func:`recovery_margins`)."""
    return within(
        recovery_margins(
            terms["rate_norm"], terms["alpha_err"], terms["beta_err"], terms["mu_err"], crit
        )
    )


def is_failure(reason, recovered, ground: str, *, xp=TORCH):
    """``(..., 1)`` bool: which episode ends are failures (the others truncate) under the env's
    ``ground`` option (:mod:`~harv_torchrl.envs.options`); ``recovered`` is the latch before
    the step."""
    failure = reason != int(Termination.NONE)
    hit = reason == int(Termination.GROUND)
    if ground == "truncate":
        failure = failure & xp.logical_not(hit)
    elif ground == "truncate_recovered":
        failure = failure & xp.logical_not(hit & recovered)
    return failure


def check_action(
    action: torch.Tensor, batch_size: torch.Size, throttle: bool, *, finite: bool = True
) -> None:
    """Raise ``ValueError`` for an action of the wrong shape (``(N, 3)`` surfaces in rad, or
    ``(N, 4)`` with the throttle) or, with ``finite``, a non-finite one (naming the rows)."""
    n_act = 4 if throttle else 3
    if finite and not torch.isfinite(action).all():
        bad = (~torch.isfinite(action).all(-1)).nonzero().flatten().tolist()
        raise ValueError(f"action must be finite; got {action[bad].tolist()} at env indices {bad}")
    if action.shape[-1:] != (n_act,) or action.shape[:-1] not in ((), batch_size):
        names = "[de, da, dr, throttle]" if throttle else "[de, da, dr] rad"
        raise ValueError(
            f"action must have shape ({batch_size.numel()}, {n_act}) {names}, "
            f"got {tuple(action.shape)}"
        )
