"""Bound files of ``harv optimal``: where the best-known recovery of a set of aircraft is kept,
and how ``harv evaluate`` finds it (:func:`load_bound`) and divides by it (:func:`ratio`).

A bound is keyed by the initial states (float32-rounded, as the env flies them) and the plant's
source hash, so it goes stale, and is no longer found, once the physics changes. ``harv evaluate``
looks in the cache (``$HARV_CACHE_DIR/bounds/``, where ``harv optimal`` stores every bound), then
among the bounds shipped with the package (:data:`SHIPPED`: the held-out batches of
docs/evaluation.md, an hour of optimisation each on a laptop CPU).
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import torch

from ..envs.initial_conditions import cache_dir, plant_fingerprint

#: Bounds shipped with the package, named ``<bound_key>.pt``.
SHIPPED = Path(__file__).resolve().parents[1] / "data" / "bounds"


def bound_key(states: torch.Tensor) -> str:
    """A hash of initial body states ``(n, 13)`` (float32-rounded, as the env flies them) and of
    the plant (a bound is stale once the physics changes)."""
    data = states.detach().to(torch.float32).cpu().contiguous().numpy().tobytes()
    return hashlib.sha256(data + plant_fingerprint().encode()).hexdigest()[:20]


def bound_path(states: torch.Tensor) -> Path | None:
    """Where the cache keeps the bound of ``states`` (None with ``HARV_CACHE_DIR=off``)."""
    root = cache_dir()
    return None if root is None else root / "bounds" / f"{bound_key(states)}.pt"


def bound_problem(data, n: int) -> str | None:
    """What is wrong with a bound record for ``n`` aircraft, or None: a dict whose
    ``altitude_lost_ft`` and ``time_to_recover_s`` are float tensors ``(n,)`` (NaN/inf where no
    recovery was found), ``recovered`` a bool ``(n,)`` and ``states`` float ``(n, 13)``."""
    from ..envs.cache import tensor_problem

    if not isinstance(data, dict):
        return f"a {type(data).__name__}, not a bound record"
    for name in ("altitude_lost_ft", "time_to_recover_s"):
        problem = tensor_problem(data.get(name), name, (n,), dtype=None, finite=False)
        if problem is None and not data[name].is_floating_point():
            problem = f"{name} has dtype {data[name].dtype}, not a float type"
        if problem is not None:
            return problem
    problem = tensor_problem(data.get("recovered"), "recovered", (n,), dtype=torch.bool)
    if problem is None and "states" in data:
        problem = tensor_problem(data["states"], "states", (n, 13), dtype=None)
    return problem


def load_bound(states: torch.Tensor, path: str | Path | None = None) -> dict | None:
    """The bound for exactly these ``states`` (from ``path``, else the cache, else
    :data:`SHIPPED`), or None. A file that cannot be read or is not a bound of ``len(states)``
    aircraft is ignored with one warning line naming it (a bound costs minutes of optimisation:
    it is not recomputed here)."""
    from ..envs.cache import load_data
    from ..outputs import warn

    if path is None:
        cached = bound_path(states)
        shipped = SHIPPED / f"{bound_key(states)}.pt"
        path = cached if cached is not None and cached.is_file() else shipped
    path = Path(path)
    if not path.is_file():
        return None
    try:
        data = load_data(path)
    except Exception as err:  # truncated, foreign, or a pickle of code (UnpicklingError)
        first = str(err).strip().splitlines()
        warn(
            f"ignoring the bound file {str(path)!r}: unreadable ({type(err).__name__}: "
            f"{first[0][:120] if first else ''}); rerun harv optimal to rebuild it"
        )
        return None
    if isinstance(data, dict) and data.get("key") != bound_key(states):
        return None  # a bound of other aircraft or of another plant
    problem = bound_problem(data, states.shape[0])
    if problem is not None:
        warn(f"ignoring the bound file {str(path)!r}: {problem}; rerun harv optimal to rebuild it")
        return None
    return data


def optimised_rows(bound: dict) -> torch.Tensor:
    """Indices of the rows whose best known is the optimiser's own history (``source``
    "optimiser (...)"), the only ones whose stored history replays to the recovery measured;
    for the others the best is a warm start's closed-loop flight."""
    own = [s.startswith("optimiser") for s in bound["source"]]
    return torch.tensor(own, dtype=torch.bool).nonzero().flatten()


def ratio(lost: torch.Tensor, bound: torch.Tensor) -> torch.Tensor:
    """Altitude lost over the best known, per aircraft (NaN where either is undefined)."""
    return torch.where(
        torch.isfinite(lost) & torch.isfinite(bound) & (bound > 0), lost / bound, math.nan
    )


__all__ = [
    "SHIPPED",
    "bound_key",
    "bound_path",
    "bound_problem",
    "load_bound",
    "optimised_rows",
    "ratio",
]
