"""Bound files of ``harv optimal``: where the best-known recovery of a set of aircraft is kept,
and how ``harv evaluate`` finds it (:func:`load_bound`) and divides by it (:func:`ratio`).

A bound is keyed by the initial states (float32-rounded, as the env flies them) and the plant's
source hash, so it goes stale, and is no longer found, once the physics changes.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import torch

from ..envs.initial_conditions import cache_dir, plant_fingerprint


def bound_key(states: torch.Tensor) -> str:
    """A hash of initial body states ``(n, 13)`` (float32-rounded, as the env flies them) and of
    the plant (a bound is stale once the physics changes)."""
    data = states.detach().to(torch.float32).cpu().contiguous().numpy().tobytes()
    return hashlib.sha256(data + plant_fingerprint().encode()).hexdigest()[:20]


def bound_path(states: torch.Tensor) -> Path | None:
    """Where the cache keeps the bound of ``states`` (None with ``HARV_CACHE_DIR=off``)."""
    root = cache_dir()
    return None if root is None else root / "bounds" / f"{bound_key(states)}.pt"


def load_bound(states: torch.Tensor, path: str | Path | None = None) -> dict | None:
    """The bound for exactly these ``states`` (from ``path`` or the cache), or None."""
    path = bound_path(states) if path is None else Path(path)
    if path is None or not path.is_file():
        return None
    data = torch.load(path, weights_only=True)
    if data.get("key") != bound_key(states):
        return None
    return data


def ratio(lost: torch.Tensor, bound: torch.Tensor) -> torch.Tensor:
    """Altitude lost over the best known, per aircraft (NaN where either is undefined)."""
    return torch.where(
        torch.isfinite(lost) & torch.isfinite(bound) & (bound > 0), lost / bound, math.nan
    )


__all__ = ["bound_key", "bound_path", "load_bound", "ratio"]
