"""Unit-quaternion attitude (scalar first, Hamilton product; rotates body vectors into NED)."""

from __future__ import annotations

import torch


def multiply(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product ``a (x) b`` of quaternions shaped ``(..., 4)``."""
    a0, a1, a2, a3 = a.unbind(-1)
    b0, b1, b2, b3 = b.unbind(-1)
    return torch.stack(
        (
            a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
        ),
        dim=-1,
    )


def axis_rotation(angle: torch.Tensor, axis: int) -> torch.Tensor:
    """Quaternion ``(..., 4)`` of a rotation by ``angle`` (rad) about body axis 0, 1 or 2."""
    half = 0.5 * angle
    zero = torch.zeros_like(half)
    parts = [torch.cos(half), zero, zero, zero]
    parts[axis + 1] = torch.sin(half)
    return torch.stack(parts, dim=-1)


def derivative(quat: torch.Tensor, omega: torch.Tensor) -> torch.Tensor:
    """Attitude kinematics ``de/dt = 0.5 * e (x) (0, omega)``; omega is body rates ``(..., 3)``."""
    e0, e1, e2, e3 = quat.unbind(-1)
    p, q, r = omega.unbind(-1)
    return 0.5 * torch.stack(
        (
            -e1 * p - e2 * q - e3 * r,
            e0 * p + e2 * r - e3 * q,
            e0 * q - e1 * r + e3 * p,
            e0 * r + e1 * q - e2 * p,
        ),
        dim=-1,
    )


def to_dcm(quat: torch.Tensor) -> torch.Tensor:
    """Body-to-NED direction cosine matrix ``(..., 3, 3)``: ``v_ned = C @ v_body``."""
    e0, e1, e2, e3 = quat.unbind(-1)
    rows = (
        (e0**2 + e1**2 - e2**2 - e3**2, 2 * (e1 * e2 - e0 * e3), 2 * (e1 * e3 + e0 * e2)),
        (2 * (e1 * e2 + e0 * e3), e0**2 - e1**2 + e2**2 - e3**2, 2 * (e2 * e3 - e0 * e1)),
        (2 * (e1 * e3 - e0 * e2), 2 * (e2 * e3 + e0 * e1), e0**2 - e1**2 - e2**2 + e3**2),
    )
    return torch.stack([torch.stack(r, dim=-1) for r in rows], dim=-2)


def down_in_body(quat: torch.Tensor) -> torch.Tensor:
    """The local vertical (NED down unit vector) in body axes ``(..., 3)``."""
    e0, e1, e2, e3 = quat.unbind(-1)
    return torch.stack(
        (2 * (e1 * e3 - e0 * e2), 2 * (e2 * e3 + e0 * e1), e0**2 - e1**2 - e2**2 + e3**2),
        dim=-1,
    )


def normalize(quat: torch.Tensor) -> torch.Tensor:
    """Project back onto the unit sphere (after an integration step)."""
    return quat / torch.linalg.vector_norm(quat, dim=-1, keepdim=True)


def to_euler(quat: torch.Tensor) -> torch.Tensor:
    """3-2-1 Euler angles (phi, theta, psi) ``(..., 3)`` rad; theta clamped at +/-90 deg."""
    e0, e1, e2, e3 = quat.unbind(-1)
    phi = torch.atan2(2 * (e0 * e1 + e2 * e3), 1 - 2 * (e1**2 + e2**2))
    theta = torch.asin((2 * (e0 * e2 - e1 * e3)).clamp(-1.0, 1.0))
    psi = torch.atan2(2 * (e0 * e3 + e1 * e2), 1 - 2 * (e2**2 + e3**2))
    return torch.stack((phi, theta, psi), dim=-1)


def from_euler(phi: torch.Tensor, theta: torch.Tensor, psi: torch.Tensor) -> torch.Tensor:
    """Quaternion of 3-2-1 Euler angles (rad)."""
    return multiply(multiply(axis_rotation(psi, 2), axis_rotation(theta, 1)), axis_rotation(phi, 0))
