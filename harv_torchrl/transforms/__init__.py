"""TorchRL transforms: the paper's reward, potential-based shaping, action-rate penalty,
altitude cost, observation normalisation, surface-rate actions and the observed last command
(:mod:`.surface_rate`, ``net.action=rate`` and ``position_observed``).

``train.py`` builds its reward from ``conf/reward/*.yaml`` (each entry a ``_target_``,
:func:`harv_torchrl.training.builders.reward_stack`). :func:`reward_transforms` gives the paper's
stacks by name for use outside Hydra (the Gymnasium twin, tests): ``two_phase``, ``pbrs``,
``pbrs_smooth``, with the project's additions (altitude, action rate) only when asked for."""

from __future__ import annotations

from typing import Literal

from torchrl.envs.transforms import Compose, Transform

from .normalization import load_norm_state, norm_state, observation_norm
from .reward_term import RewardTerm
from .rewards import ActionRatePenalty, AltitudePenalty, PotentialShaping, TwoPhaseReward
from .surface_rate import LastCommandObservation, SurfaceRateAction

RewardName = Literal["pbrs", "two_phase", "pbrs_smooth"]
REWARDS: tuple[str, ...] = ("pbrs", "two_phase", "pbrs_smooth")


def reward_transforms(
    name: RewardName = "pbrs",
    *,
    gamma: float = 0.99,
    two_phase: dict | None = None,
    shaping: dict | None = None,
    action_rate: dict | None = None,
    altitude: dict | None = None,
    altitude_relative: dict | None = None,
) -> Compose:
    """The transforms of a named reward: ``pbrs`` (paper: two-phase + shaping), ``two_phase``
    (no shaping), ``pbrs_smooth`` (+ action-rate penalty). Keyword dicts override weights;
    ``altitude`` and ``action_rate`` (dicts, default none) append :class:`AltitudePenalty` and
    :class:`ActionRatePenalty` to any of them; ``altitude_relative`` (a dict with ``scale_ft``)
    a second, relative :class:`AltitudePenalty` beside the linear one. The weights default to
    the paper's, so ``reward_transforms("pbrs")`` is not ``train.py``'s ``reward=pbrs``
    (``conf/reward/pbrs.yaml``: tuned weights, the altitude and action-rate costs, the tracking
    gated by the latch); pass that file's entries as keywords for the default run's reward."""
    if name not in REWARDS:
        raise ValueError(f"unknown reward {name!r}; choose one of {REWARDS}")
    parts: list[Transform] = [TwoPhaseReward(**(two_phase or {}))]
    if name in ("pbrs", "pbrs_smooth"):
        parts.append(PotentialShaping(gamma=gamma, **(shaping or {})))
    if name == "pbrs_smooth" or action_rate is not None:
        parts.append(ActionRatePenalty(**(action_rate or {})))
    if altitude is not None:
        parts.append(AltitudePenalty(**altitude))
    if altitude_relative is not None:
        spec = dict(altitude_relative)
        if spec.get("scale_ft") is None:
            raise ValueError(
                "reward altitude_relative needs scale_ft (ft), e.g. {weight: 300, scale_ft: 300}"
            )
        parts.append(AltitudePenalty(name="altitude_relative", **spec))
    return Compose(*parts)


__all__ = [
    "REWARDS",
    "ActionRatePenalty",
    "AltitudePenalty",
    "PotentialShaping",
    "RewardTerm",
    "LastCommandObservation",
    "SurfaceRateAction",
    "TwoPhaseReward",
    "load_norm_state",
    "norm_state",
    "observation_norm",
    "reward_transforms",
]
