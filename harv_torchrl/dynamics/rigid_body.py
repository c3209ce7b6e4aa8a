"""Rigid-body rotational dynamics with the full inertia tensor (body axes, x-z plane of symmetry).

``docs/MODEL.md`` section 3; the form is Stevens, Lewis & Johnson, *Aircraft Control and
Simulation*, 3rd ed., eq. (1.7-4) with Gamma = Ixx*Izz - Ixz^2. ``params.principal_axes`` drops
Ixz, which is the paper's equations (4)-(6).
"""

from __future__ import annotations

import torch

from .params import HarvParams


def angular_acceleration(
    omega: torch.Tensor,
    moments: torch.Tensor,
    params: HarvParams,
) -> torch.Tensor:
    """Body angular acceleration ``(..., 3)`` rad/s^2 from rates ``(..., 3)`` rad/s and
    moments about the cg ``(..., 3)`` ft*lbf."""
    p, q, r = omega.unbind(-1)
    l, m, n = moments.unbind(-1)
    Ixx, Iyy, Izz = params.Ixx, params.Iyy, params.Izz
    Ixz = params.Ixz * 0.0 if params.principal_axes else params.Ixz
    gam = Ixx * Izz - Ixz**2
    roll = l + Ixz * p * q + (Iyy - Izz) * q * r
    yaw = n + (Ixx - Iyy) * p * q - Ixz * q * r
    pdot = (Izz * roll + Ixz * yaw) / gam
    qdot = (m + (Izz - Ixx) * p * r + Ixz * (r**2 - p**2)) / Iyy
    rdot = (Ixz * roll + Ixx * yaw) / gam
    return torch.stack((pdot, qdot, rdot), dim=-1)
