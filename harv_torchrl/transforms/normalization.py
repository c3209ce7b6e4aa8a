"""Observation normalisation whose running statistics can be saved and restored."""

from __future__ import annotations

from typing import Any

import torch
from torchrl.envs.transforms import VecNormV2


def observation_norm(
    *,
    decay: float = 0.99999,
    eps: float = 1e-4,
    keys: tuple[str, ...] = ("observation", "privileged"),
) -> VecNormV2:
    """Running mean/std normalisation of ``keys`` in place (each with its own statistics),
    pooled over the batch of aircraft (``reduce_batch_dims=True``)."""
    return VecNormV2(
        in_keys=list(keys), out_keys=list(keys), decay=decay, eps=eps, reduce_batch_dims=True
    )


def _detached_copy(value: Any) -> Any:
    # VecNormV2 keeps its statistics in the module's ``_extra_state``, a nested dict of tensors.
    if isinstance(value, torch.Tensor):
        return value.detach().clone()
    if isinstance(value, dict):
        return {k: _detached_copy(v) for k, v in value.items()}
    return value


def norm_state(norm: VecNormV2) -> dict[str, Any]:
    """The statistics as a plain (nested) dict of tensors, copied (for checkpoints)."""
    return _detached_copy(norm.state_dict())


def load_norm_state(norm: VecNormV2, state: dict[str, Any]) -> VecNormV2:
    """Restore statistics saved by :func:`norm_state`. The tensors are copied: VecNormV2 updates
    its statistics in place, which would otherwise write through to ``state``."""
    norm.load_state_dict(_detached_copy(state))
    return norm
