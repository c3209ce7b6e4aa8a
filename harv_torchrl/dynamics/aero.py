"""HARV aerodynamics: table lookup in alpha, coefficient build-up, forces and moments at the cg.

Reference: ``docs/MODEL.md`` section 2; data ``harv_aero.json`` (NASA F/A-18 HARV
derivative database, alpha -14..90 deg in 4 deg steps, derivatives per degree).

All 33 columns are interpolated with one gather. Outside [-14, 90] deg the end values are held
(the environment terminates there; see ``docs/DATA.md``).
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from .params import RAD2DEG, HarvParams

N_LAT = 7  # per lateral coefficient: _b, _p, _r, _da, _del, _der, _dr
N_LON = 4  # per longitudinal coefficient: 0, _q, _del, _der


def interpolate_table(alpha: torch.Tensor, params: HarvParams) -> torch.Tensor:
    """All table columns at angle of attack ``alpha`` (rad, shape ``(...)``) -> ``(..., 33)``."""
    a0 = params.alpha_deg[0]
    step = params.alpha_deg[1] - params.alpha_deg[0]
    x = (alpha * RAD2DEG - a0) / step
    n = params.table.shape[-2]
    # A NaN alpha (a diverged state) picks row 0 instead of an invalid index; the caller sees
    # the NaN in the result and terminates that aircraft.
    i = torch.nan_to_num(torch.floor(x.detach()), nan=0.0).clamp(0, n - 2).long()
    f = (x - i.to(x.dtype)).clamp(0.0, 1.0).unsqueeze(-1)
    lo = params.table[i]
    hi = params.table[i + 1]
    return (lo + f * (hi - lo)) * params.coef_scale


class AeroCoefficients(NamedTuple):
    """Non-dimensional coefficients, each shaped ``(...)``.

    CD, CL in stability axes (drag along -x_s, lift along -z_s); CY body side force;
    Cl, Cm, Cn body rolling, pitching and yawing moments about the moment reference point.
    """

    CD: torch.Tensor
    CL: torch.Tensor
    CY: torch.Tensor
    Cl: torch.Tensor
    Cm: torch.Tensor
    Cn: torch.Tensor


def coefficients(
    alpha: torch.Tensor,
    beta: torch.Tensor,
    V: torch.Tensor,
    omega: torch.Tensor,
    surfaces: torch.Tensor,
    params: HarvParams,
) -> AeroCoefficients:
    """Coefficient build-up of ``docs/MODEL.md`` section 2.

    Args:
        alpha, beta: ``(...)`` rad. V: ``(...)`` ft/s (floored at 1 ft/s in the rate terms).
        omega: ``(..., 3)`` body rates p, q, r in rad/s.
        surfaces: ``(..., 3)`` de, da, dr in rad; de drives both stabilators (del = der = de).
    """
    c = interpolate_table(alpha, params)
    Vs = V.clamp_min(1.0)
    kb = params.b / (2.0 * Vs) * RAD2DEG
    kq = params.cbar / (2.0 * Vs) * RAD2DEG
    p, q, r = omega.unbind(-1)
    de, da, dr = (surfaces * RAD2DEG).unbind(-1)
    lat = torch.stack((beta * RAD2DEG, kb * p, kb * r, da, de, de, dr), dim=-1)
    lon = torch.stack((torch.ones_like(q), kq * q, de, de), dim=-1)
    c_lat = c[..., : 3 * N_LAT].unflatten(-1, (3, N_LAT))
    c_lon = c[..., 3 * N_LAT :].unflatten(-1, (3, N_LON))
    CY, Cl, Cn = (c_lat * lat.unsqueeze(-2)).sum(-1).unbind(-1)
    CD, CL, Cm = (c_lon * lon.unsqueeze(-2)).sum(-1).unbind(-1)
    return AeroCoefficients(CD, CL, CY, Cl, Cm, Cn)


class AeroLoads(NamedTuple):
    """Aerodynamic loads: drag, lift, side force (lbf) and body moments about the cg (ft*lbf)."""

    D: torch.Tensor  # (...)
    L: torch.Tensor  # (...)
    Y: torch.Tensor  # (...)
    moments: torch.Tensor  # (..., 3): l, m, n


def loads(
    coeffs: AeroCoefficients,
    alpha: torch.Tensor,
    qbar: torch.Tensor,
    params: HarvParams,
) -> AeroLoads:
    """Forces and moments about the cg; the moment-reference offset terms of ``docs/MODEL.md``
    section 2."""
    qS = qbar * params.S
    D = qS * coeffs.CD
    L = qS * coeffs.CL
    Y = qS * coeffs.CY
    ca, sa = torch.cos(alpha), torch.sin(alpha)
    l = qS * params.b * coeffs.Cl + params.zref * Y
    m = (
        qS * params.cbar * coeffs.Cm
        - params.xref * (L * ca + D * sa)
        + params.zref * (-L * sa + D * ca)
    )
    n = qS * params.b * coeffs.Cn - params.xref * Y
    return AeroLoads(D, L, Y, torch.stack((l, m, n), dim=-1))
