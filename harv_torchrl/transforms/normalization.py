"""Observation normalisation whose running statistics can be saved and restored."""

from __future__ import annotations

import warnings
from typing import Any

import torch
from torchrl.envs.transforms import VecNormV2


class BatchVecNorm(VecNormV2):
    """``VecNormV2`` with ``reduce_batch_dims=True`` over the env's batch of aircraft.

    TorchRL warns on every attach to a batched env that this support is "experimental and
    subject to change". Here it is the only use, and it is pinned by tests (the statistics pool
    over the batch: ``tests/transforms``; a resumed run and an exported policy normalise
    exactly as training did: ``tests/training``), so a user could not act on the warning: it is
    silenced for that one message, where it is raised."""

    def set_container(self, container) -> None:
        with warnings.catch_warnings():
            warnings.filterwarnings(
                "ignore",
                message="Support of .* for containers with non-empty batch-size is experimental",
                category=UserWarning,
            )
            super().set_container(container)


def observation_norm(
    *,
    decay: float = 0.99999,
    eps: float = 1e-4,
    keys: tuple[str, ...] = ("observation", "privileged"),
) -> VecNormV2:
    """Running mean/std normalisation of ``keys`` in place (each with its own statistics),
    pooled over the batch of aircraft (``reduce_batch_dims=True``, :class:`BatchVecNorm`)."""
    return BatchVecNorm(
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
