"""The engine with a throttle (the env's ``throttle`` option): thrust from idle to military power,
lapsed with air density."""

from __future__ import annotations

from functools import cache

import torch

from .atmosphere import density
from .params import THRUST_LAPSE


@cache
def _sea_level_density() -> float:
    return float(density(torch.zeros((), dtype=torch.float64)))


def throttle_thrust(
    h: torch.Tensor, idle: torch.Tensor, throttle: torch.Tensor, max_thrust: float
) -> torch.Tensor:
    """Thrust (lbf) at altitude ``h`` ft for a throttle in [0, 1]: idle plus that share of the
    military power still available there, ``max_thrust (rho / rho_0) ** THRUST_LAPSE`` (never
    below idle)."""
    rho0 = _sea_level_density()
    available = (max_thrust * (density(h) / rho0) ** THRUST_LAPSE).clamp_min(idle)
    return idle + throttle * (available - idle)
