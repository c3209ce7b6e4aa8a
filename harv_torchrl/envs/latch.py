"""The recovery latch, as a pure function of one control step.

An aircraft *recovers* once the recovered condition
(:func:`~harv_torchrl.envs.terms.in_recovered_condition`, the tolerances of
:class:`~harv_torchrl.envs.terms.RecoveryCriteria`) has held for ``hold_periods`` further
control periods after the sample where it began. The time to recover and the altitude lost are
taken at that first sample, as the offline metrics do
(:func:`~harv_torchrl.evaluation.metrics.recovery_index`; a test holds the two equal).
"""

from __future__ import annotations

from collections.abc import Mapping

import torch

#: The tensordict entries the latch reads and writes, ``(N, 1)`` each.
LATCH_KEYS: tuple[str, ...] = (
    "cond_time",
    "cond_start_t",
    "cond_start_h",
    "recovered",
    "time_to_recover",
    "altitude_lost",
)


def initial_latch(h0: torch.Tensor) -> dict[str, torch.Tensor]:
    """The latch at handover: condition not held (``cond_time`` -1), not recovered, time to
    recover and altitude lost -1; ``h0`` ``(N, 1)`` the handover altitude (ft)."""
    zero = torch.zeros_like(h0)
    return {
        "cond_time": zero - 1,
        "cond_start_t": zero.clone(),
        "cond_start_h": h0.clone(),
        "recovered": torch.zeros_like(h0, dtype=torch.bool),
        "time_to_recover": zero - 1,
        "altitude_lost": zero - 1,
    }


def update_latch(
    prev: Mapping[str, torch.Tensor],
    cond: torch.Tensor,
    t: torch.Tensor,
    h: torch.Tensor,
    h_handover: torch.Tensor,
    *,
    period: float,
    hold_periods: int,
) -> dict[str, torch.Tensor]:
    """The latch after a sample: ``prev`` the :data:`LATCH_KEYS` before it, ``cond`` ``(N, 1)``
    whether the recovered condition holds now, ``t`` ``(N, 1)`` seconds since handover, ``h``
    ``(N, 1)`` altitude (ft). ``cond_time`` is the seconds the condition has held (0 at its
    first sample, -1 outside it), counted in whole periods so float32 time cannot drift."""
    before = prev["cond_time"]
    held = torch.where(before >= 0, torch.round(before / period) + 1, torch.zeros_like(before))
    entering = cond & (before < 0)
    start_t = torch.where(entering, t, prev["cond_start_t"])
    start_h = torch.where(entering, h, prev["cond_start_h"])
    newly = cond & (held >= hold_periods) & ~prev["recovered"]
    return {
        "cond_time": torch.where(cond, held * period, -torch.ones_like(t)),
        "cond_start_t": start_t,
        "cond_start_h": start_h,
        "recovered": prev["recovered"] | newly,
        "time_to_recover": torch.where(newly, start_t, prev["time_to_recover"]),
        "altitude_lost": torch.where(newly, h_handover - start_h, prev["altitude_lost"]),
    }
