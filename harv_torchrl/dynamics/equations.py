"""Equations of motion of the HARV in body axes: the function every integrator steps.

Reads top to bottom as ``docs/MODEL.md``: air data, coefficients, forces and moments, rigid body,
kinematics. Flat non-rotating earth, still air, thrust along body x.
"""

from __future__ import annotations

import torch

from . import aero
from . import quaternion as quat_
from .atmosphere import density
from .frames import air_data
from .params import HarvParams
from .rigid_body import angular_acceleration
from .state import QUAT, RATES, VEL, H


def state_derivative(
    x: torch.Tensor,
    u: torch.Tensor,
    params: HarvParams,
    rho: torch.Tensor | None = None,
) -> torch.Tensor:
    """Time derivative of the body state.

    Args:
        x: ``(..., 13)`` body state (see :mod:`~harv_torchrl.dynamics.state`).
        u: ``(..., 4)`` controls [de, da, dr (rad), T (lbf)], already saturated.
        params: airframe and table, broadcastable over the batch.
        rho: optional fixed air density (slug/ft^3) replacing the standard atmosphere;
            ``rho = 0`` switches the aerodynamics off.

    Returns:
        ``(..., 13)`` dx/dt.
    """
    vel, omega, e = x[..., VEL], x[..., RATES], x[..., QUAT]
    V, alpha, beta = air_data(vel)
    rho = (
        density(x[..., H]) if rho is None else torch.as_tensor(rho, dtype=x.dtype, device=x.device)
    )
    qbar = 0.5 * rho * V**2

    c = aero.coefficients(alpha, beta, V, omega, u[..., :3], params)
    f = aero.loads(c, alpha, qbar, params)

    ca, sa = torch.cos(alpha), torch.sin(alpha)
    force = torch.stack(
        (-f.D * ca + f.L * sa + u[..., 3], f.Y, -f.D * sa - f.L * ca),
        dim=-1,
    )
    gravity = params.g.unsqueeze(-1) * quat_.down_in_body(e)
    vel_dot = force / params.mass.unsqueeze(-1) + gravity - torch.linalg.cross(omega, vel)
    omega_dot = angular_acceleration(omega, f.moments, params)

    e_dot = quat_.derivative(e, omega)
    v_ned = (quat_.to_dcm(e) * vel.unsqueeze(-2)).sum(-1)
    pos_dot = v_ned * torch.tensor((1.0, 1.0, -1.0), dtype=x.dtype, device=x.device)
    return torch.cat((vel_dot, omega_dot, e_dot, pos_dot), dim=-1)
