"""Observation normalisation whose running statistics can be saved and restored."""

from __future__ import annotations

import torch
from torchrl.envs.transforms import VecNormV2


def observation_norm(*, decay: float = 0.99999, eps: float = 1e-4) -> VecNormV2:
    """Running mean/std normalisation of ``"observation"`` in place, statistics pooled over the
    batch of aircraft (``reduce_batch_dims=True``)."""
    return VecNormV2(in_keys=["observation"], out_keys=["observation"], decay=decay, eps=eps,
                     reduce_batch_dims=True)


def norm_state(norm: VecNormV2) -> dict[str, torch.Tensor]:
    """The statistics as a plain dict of tensors (for checkpoints)."""
    return {k: v.detach().clone() for k, v in norm.state_dict().items()}


def load_norm_state(norm: VecNormV2, state: dict[str, torch.Tensor]) -> VecNormV2:
    """Restore statistics saved by :func:`norm_state`."""
    norm.load_state_dict(state)
    return norm
