"""The recovery latch, as a pure function of one control step, written once over an array
namespace (:mod:`harv_torchrl.xp`: the batched env's tensors, the fast path's floats).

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

from ..xp import TORCH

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
    prev: Mapping,
    cond,
    t,
    h,
    h_handover,
    *,
    period: float,
    hold_periods: int,
    xp=TORCH,
) -> dict:
    """The latch after a sample: ``prev`` the :data:`LATCH_KEYS` before it, ``cond`` ``(N, 1)``
    whether the recovered condition holds now, ``t`` ``(N, 1)`` seconds since handover, ``h``
    ``(N, 1)`` altitude (ft); with ``xp=SCALAR`` (:mod:`harv_torchrl.xp`) each is one
    aircraft's float or bool. ``cond_time`` is the seconds the condition has held (0 at its
    first sample, -1 outside it), counted in whole periods so float32 time cannot drift."""
    before = prev["cond_time"]
    held = xp.where(before >= 0, xp.round(before / period) + 1, xp.zeros_like(before))
    entering = cond & (before < 0)
    start_t = xp.where(entering, t, prev["cond_start_t"])
    start_h = xp.where(entering, h, prev["cond_start_h"])
    newly = cond & (held >= hold_periods) & xp.logical_not(prev["recovered"])
    return {
        "cond_time": xp.where(cond, held * period, -xp.ones_like(t)),
        "cond_start_t": start_t,
        "cond_start_h": start_h,
        "recovered": prev["recovered"] | newly,
        "time_to_recover": xp.where(newly, start_t, prev["time_to_recover"]),
        "altitude_lost": xp.where(newly, h_handover - start_h, prev["altitude_lost"]),
    }
