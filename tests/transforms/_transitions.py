"""Hand-built transitions for reward-transform tests.

A transition is a tensordict with the state s's ``("reward_terms", name)`` at the root and s''s
under ``"next"`` together with ``"next", "reward"`` (the env's own part, 0 unless failing) and
``"next", "terminated"``, which is what the transforms' ``forward`` reads on collected data.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

from harv_torchrl.envs import TERM_NAMES


def terms(batch: int, dtype: torch.dtype, **values) -> TensorDict:
    """``TERM_NAMES`` as ``(batch, 1)`` columns; unnamed terms are 0. A value may be a float
    (every row) or a sequence of ``batch`` floats."""
    unknown = set(values) - set(TERM_NAMES)
    if unknown:
        raise ValueError(f"unknown reward terms {sorted(unknown)}")

    def column(v):
        return torch.as_tensor(v, dtype=dtype).reshape(-1, 1).expand(batch, 1).clone()

    return TensorDict({k: column(values.get(k, 0.0)) for k in TERM_NAMES}, batch_size=[batch])


def transition(
    next_terms: dict,
    state_terms: dict | None = None,
    *,
    batch: int = 1,
    reward: float = 0.0,
    terminated=False,
    dtype: torch.dtype = torch.float32,
) -> TensorDict:
    """One transition (or ``batch`` of them) from ``state_terms`` to ``next_terms``."""
    flag = torch.as_tensor(terminated).reshape(-1, 1).expand(batch, 1).clone()
    nxt = TensorDict(
        {
            "reward_terms": terms(batch, dtype, **next_terms),
            "reward": torch.full((batch, 1), reward, dtype=dtype),
            "terminated": flag,
            "truncated": torch.zeros_like(flag),
        },
        batch_size=[batch],
    )
    return TensorDict(
        {"reward_terms": terms(batch, dtype, **(state_terms or {})), "next": nxt},
        batch_size=[batch],
    )
