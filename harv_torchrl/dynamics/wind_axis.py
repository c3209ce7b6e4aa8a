"""The paper's wind-axis equations of motion, in the consistent form of ``docs/MODEL.md``
section 4.

State ``x = (..., 10) = [V, alpha, beta, p, q, r, mu, gamma, chi, h]``, controls
``u = (..., 4) = [de, da, dr, T]``. This form divides by cos(beta) and cos(gamma): it is what trim
and continuation work in, never what the environment integrates (that is
:func:`~harv_torchrl.dynamics.equations.state_derivative`, quaternion based). The two agree wherever
this one is defined (``tests/dynamics/test_wind_axis.py``).
"""

from __future__ import annotations

import torch

from . import aero
from .atmosphere import density
from .params import HarvParams, default_params
from .rigid_body import angular_acceleration


def wind_axis_derivatives(
    x: torch.Tensor,
    u: torch.Tensor,
    params: HarvParams | None = None,
    rho: torch.Tensor | float | None = None,
) -> torch.Tensor:
    """d/dt of the wind-axis state ``(..., 10)``; ``rho`` (slug/ft^3) overrides the atmosphere."""
    if params is None:
        params = default_params(dtype=x.dtype, device=x.device)
    V, alpha, beta, p, q, r, mu, gamma, chi, h = x.unbind(-1)
    omega = x[..., 3:6]
    rho = density(h) if rho is None else torch.as_tensor(rho, dtype=x.dtype, device=x.device)
    qbar = 0.5 * rho * V**2
    c = aero.coefficients(alpha, beta, V, omega, u[..., :3], params)
    f = aero.loads(c, alpha, qbar, params)
    T = u[..., 3]
    m, g = params.mass, params.g

    ca, sa, cb, sb = torch.cos(alpha), torch.sin(alpha), torch.cos(beta), torch.sin(beta)
    cm, sm, cg, sg = torch.cos(mu), torch.sin(mu), torch.cos(gamma), torch.sin(gamma)
    tb = sb / cb
    fx = -f.D * cb + f.Y * sb + T * ca * cb
    fy = f.D * sb + f.Y * cb - T * ca * sb
    fz = -f.L - T * sa

    V_dot = fx / m - g * sg
    gamma_dot = -(sm * fy + cm * fz) / (m * V) - g * cg / V
    chi_dot = (cm * fy - sm * fz) / (m * V * cg)
    alpha_dot = q - tb * (p * ca + r * sa) - cm / cb * gamma_dot - sm * cg / cb * chi_dot
    beta_dot = p * sa - r * ca - sm * gamma_dot + cm * cg * chi_dot
    mu_dot = ca / cb * p + sa / cb * r + tb * cm * gamma_dot + (sg + tb * sm * cg) * chi_dot
    h_dot = V * sg
    pqr_dot = angular_acceleration(omega, f.moments, params)
    return torch.stack(
        (V_dot, alpha_dot, beta_dot, *pqr_dot.unbind(-1), mu_dot, gamma_dot, chi_dot, h_dot),
        dim=-1,
    )
