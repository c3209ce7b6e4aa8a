"""Actuators: position saturation (paper eq. (14) sat(u)) and an optional rate-limited model.

Limits are the paper's (section IV): stabilator [-25, 10] deg, aileron +/-25 deg,
rudder +/-30 deg; rate limits are the HARV's (stabilator 40, aileron 100, rudder 82 deg/s).
"""

from __future__ import annotations

import torch

from .params import surface_limits_rad, surface_rate_limits_radps

_ORDER = ("stabilator", "aileron", "rudder")


def surface_bounds(
    dtype: torch.dtype = torch.float64,
    device=None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Lower and upper position limits ``(3,)`` rad for [de, da, dr]."""
    lim = surface_limits_rad()
    lo = torch.tensor([lim[k][0] for k in _ORDER], dtype=dtype, device=device)
    hi = torch.tensor([lim[k][1] for k in _ORDER], dtype=dtype, device=device)
    return lo, hi


def rate_bounds(dtype: torch.dtype = torch.float64, device=None) -> torch.Tensor:
    """Surface rate limits ``(3,)`` rad/s for [de, da, dr]."""
    rl = surface_rate_limits_radps()
    return torch.tensor([rl[k] for k in _ORDER], dtype=dtype, device=device)


def saturate(cmd: torch.Tensor, lo: torch.Tensor, hi: torch.Tensor) -> torch.Tensor:
    """Clamp surface commands ``(..., 3)`` rad to position limits."""
    return torch.maximum(torch.minimum(cmd, hi), lo)


def rate_limited(
    position: torch.Tensor,
    cmd: torch.Tensor,
    rate: torch.Tensor,
    dt: float,
    lo: torch.Tensor,
    hi: torch.Tensor,
) -> torch.Tensor:
    """Next surface position ``(..., 3)``: move toward the saturated command at most
    ``rate * dt`` per step (an ideal rate-limited servo)."""
    target = saturate(cmd, lo, hi)
    step = rate * dt
    return position + torch.maximum(torch.minimum(target - position, step), -step)
