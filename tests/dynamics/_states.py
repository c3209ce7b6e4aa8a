"""Random non-singular wind-axis states and controls shared by the plant tests (float64)."""

from __future__ import annotations

import math

import torch

from harv_torchrl.dynamics import DEG


def random_wind_states(
    n: int,
    seed: int = 0,
    *,
    max_beta_deg: float = 60.0,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``n`` wind states ``(n, 10)`` (|beta| < max_beta_deg, |gamma| < 80 deg, V 150-800 ft/s,
    alpha over the whole table) and controls ``(n, 4)`` within the surface limits."""
    g = torch.Generator().manual_seed(seed)

    def uniform(lo, hi):
        return lo + (hi - lo) * torch.rand(n, generator=g, dtype=torch.float64)

    xw = torch.stack(
        (
            uniform(150.0, 800.0),
            uniform(-14.0, 90.0) * DEG,
            uniform(-max_beta_deg, max_beta_deg) * DEG,
            uniform(-2.0, 2.0),
            uniform(-2.0, 2.0),
            uniform(-2.0, 2.0),
            uniform(-math.pi, math.pi),
            uniform(-80.0, 80.0) * DEG,
            uniform(-math.pi, math.pi),
            uniform(2_000.0, 40_000.0),
        ),
        dim=-1,
    )
    u = torch.stack(
        (
            uniform(-25.0, 10.0) * DEG,
            uniform(-25.0, 25.0) * DEG,
            uniform(-30.0, 30.0) * DEG,
            uniform(0.0, 15_000.0),
        ),
        dim=-1,
    )
    return xw, u
