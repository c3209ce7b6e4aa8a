"""Air data and frame conversions: body state <-> wind-axis state, and the plant's outputs.

Wind angles come from the local vertical expressed in body axes, so they are defined at any
attitude; mu and chi are the usual wind-axis bank and heading and are ill-defined only where the
flight path itself is vertical (they are outputs, never integrated).
"""

from __future__ import annotations

import math

import torch

from . import quaternion as quat_
from .state import POS, QUAT, RATES, VEL


def wrap_angle(x: torch.Tensor) -> torch.Tensor:
    """Wrap angles (rad) to [-pi, pi): the one definition every error on mu or heading uses."""
    return torch.remainder(x + math.pi, 2 * math.pi) - math.pi


def air_data(vel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Airspeed V (ft/s), angle of attack alpha and sideslip beta (rad) from body velocity
    ``(..., 3)`` (still air)."""
    u, v, w = vel.unbind(-1)
    V = torch.sqrt(u**2 + v**2 + w**2)
    alpha = torch.atan2(w, u)
    beta = torch.atan2(v, torch.sqrt(u**2 + w**2))
    return V, alpha, beta


def wind_axes_in_body(alpha: torch.Tensor, beta: torch.Tensor) -> torch.Tensor:
    """Rows: the wind x, y, z unit vectors in body axes, ``(..., 3, 3)`` (= T_wb)."""
    ca, sa, cb, sb = torch.cos(alpha), torch.sin(alpha), torch.cos(beta), torch.sin(beta)
    z = torch.zeros_like(ca)
    return torch.stack(
        (
            torch.stack((ca * cb, sb, sa * cb), -1),
            torch.stack((-ca * sb, cb, -sa * sb), -1),
            torch.stack((-sa, z, ca), -1),
        ),
        dim=-2,
    )


def flight_path_angles(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Wind-axis bank mu, flight-path angle gamma and heading chi (rad) of a body state."""
    _, alpha, beta = air_data(x[..., VEL])
    Twb = wind_axes_in_body(alpha, beta)
    down = quat_.down_in_body(x[..., QUAT])
    d = (Twb * down.unsqueeze(-2)).sum(-1)  # down-components of the wind axes
    mu = torch.atan2(d[..., 1], d[..., 2])
    gamma = torch.atan2(-d[..., 0], torch.sqrt(d[..., 1] ** 2 + d[..., 2] ** 2))
    dcm = quat_.to_dcm(x[..., QUAT])
    v_ned = (dcm * Twb[..., 0, :].unsqueeze(-2)).sum(-1)
    chi = torch.atan2(v_ned[..., 1], v_ned[..., 0])
    return mu, gamma, chi


def body_to_wind(x: torch.Tensor) -> torch.Tensor:
    """Wind-axis state ``(..., 10)`` [V, alpha, beta, p, q, r, mu, gamma, chi, h] of a body state
    ``(..., 13)``."""
    V, alpha, beta = air_data(x[..., VEL])
    mu, gamma, chi = flight_path_angles(x)
    p, q, r = x[..., RATES].unbind(-1)
    return torch.stack((V, alpha, beta, p, q, r, mu, gamma, chi, x[..., POS][..., 2]), dim=-1)


def wind_to_body(
    xw: torch.Tensor, north: torch.Tensor | float = 0.0, east: torch.Tensor | float = 0.0
) -> torch.Tensor:
    """Body state ``(..., 13)`` of a wind-axis state ``(..., 10)``.

    The attitude is the rotation sequence NED -(chi, z)-> -(gamma, y)-> -(mu, x)-> wind
    -(-beta, z)-> -(alpha, y)-> body.
    """
    V, alpha, beta, p, q, r, mu, gamma, chi, h = xw.unbind(-1)
    e = quat_.axis_rotation(chi, 2)
    for angle, axis in ((gamma, 1), (mu, 0), (-beta, 2), (alpha, 1)):
        e = quat_.multiply(e, quat_.axis_rotation(angle, axis))
    vel = V.unsqueeze(-1) * torch.stack(
        (torch.cos(alpha) * torch.cos(beta), torch.sin(beta), torch.sin(alpha) * torch.cos(beta)),
        dim=-1,
    )
    n = torch.as_tensor(north, dtype=xw.dtype, device=xw.device).expand_as(h)
    ea = torch.as_tensor(east, dtype=xw.dtype, device=xw.device).expand_as(h)
    return torch.cat((vel, torch.stack((p, q, r), -1), e, torch.stack((n, ea, h), -1)), dim=-1)


def flight_outputs(x: torch.Tensor) -> torch.Tensor:
    """The plant outputs ``(..., 13)`` in :data:`~harv_torchrl.dynamics.state.OUTPUTS` order:
    V, alpha, beta, p, q, r, mu, gamma, chi, phi, theta, psi, h."""
    xw = body_to_wind(x)
    euler = quat_.to_euler(x[..., QUAT])
    return torch.cat((xw[..., :9], euler, xw[..., 9:]), dim=-1)
