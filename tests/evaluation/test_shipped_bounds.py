"""The bounds shipped with the package (``harv_torchrl/data/bounds``): each is named by its key,
is a valid bound of the current plant (a physics change makes it stale: rerun ``harv optimal``
with the settings it records), and ``harv evaluate`` finds it with the cache off."""

from __future__ import annotations

import pytest
import torch

from harv_torchrl.evaluation.bounds import SHIPPED, bound_key, bound_problem, load_bound

FILES = sorted(SHIPPED.glob("*.pt"))


def test_bounds_are_shipped():
    assert FILES, f"no bound files in {SHIPPED}"


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_a_shipped_bound_is_current_and_found_without_the_cache(path, monkeypatch):
    monkeypatch.setenv("HARV_CACHE_DIR", "off")
    data = torch.load(path, weights_only=True)
    n = data["states"].shape[0]
    assert bound_problem(data, n) is None
    # its name is its key, and the key of its states under today's plant: not stale
    assert path.stem == data["key"] == bound_key(data["states"])
    found = load_bound(data["states"])
    assert found is not None and torch.equal(found["altitude_lost_ft"], data["altitude_lost_ft"])
    # the convergence ends at the bound, never rising from the warm starts' flights
    conv = data["convergence"]["altitude_lost_ft"]
    assert torch.equal(conv[-1].nan_to_num(-1e9), data["altitude_lost_ft"].nan_to_num(-1e9))
    assert bool((conv[1:] <= conv[:-1]).logical_or(conv[1:].isnan()).all())
    assert load_bound(data["states"] + 1.0) is None  # other aircraft: no bound
