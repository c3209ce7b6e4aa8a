"""U.S. Standard Atmosphere 1976, 0-86 km geometric altitude, batched and differentiable.

Source: NOAA/NASA/USAF, *U.S. Standard Atmosphere, 1976* (NOAA-S/T 76-1562), Table 4 (layer base
geopotential heights, temperatures and lapse rates) with the hydrostatic pressure law. Input
altitude is geometric, in feet; it is converted to geopotential height with the Earth radius
r0 = 6,356,766 m of the standard. Outputs are in slug/ft^3, lbf/ft^2, degrees Rankine and ft/s.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

FT: float = 0.3048  # m per ft
R0_M: float = 6_356_766.0
G0: float = 9.80665
M_AIR: float = 0.0289644  # kg/mol
R_STAR: float = 8.31432  # J/(mol K), the 1976 standard's value
R_AIR: float = R_STAR / M_AIR  # 287.053 J/(kg K)
GAMMA: float = 1.4

# Layer bases: geopotential height [m], temperature [K], lapse rate [K/m], pressure [Pa].
_H_BASE = (0.0, 11_000.0, 20_000.0, 32_000.0, 47_000.0, 51_000.0, 71_000.0)
_T_BASE = (288.15, 216.65, 216.65, 228.65, 270.65, 270.65, 214.65)
_LAPSE = (-0.0065, 0.0, 0.001, 0.0028, 0.0, -0.0028, -0.002)
_P_BASE = (101_325.0, 22_632.06, 5_474.889, 868.0187, 110.9063, 66.93887, 3.956420)

#: Valid geometric altitude range of this model, ft (-5 km .. 86 km).
ALTITUDE_RANGE_FT: tuple[float, float] = (-5_000.0 / FT, 86_000.0 / FT)

KG_M3_TO_SLUG_FT3: float = FT**3 / 14.5939029
PA_TO_PSF: float = 1.0 / 47.880259


class Atmosphere(NamedTuple):
    """Air properties, each shaped like the altitude input."""

    rho: torch.Tensor  # slug/ft^3
    pressure: torch.Tensor  # lbf/ft^2
    temperature: torch.Tensor  # deg R
    sound_speed: torch.Tensor  # ft/s


def atmosphere(h_ft: torch.Tensor) -> Atmosphere:
    """Standard-atmosphere properties at geometric altitude ``h_ft`` (any shape, ft).

    Below -5 km the troposphere law is extrapolated and above 86 km the top layer's; callers
    at the user-facing edge check :data:`ALTITUDE_RANGE_FT` (see :func:`check_altitude`).
    """
    dt, dev = h_ft.dtype, h_ft.device
    h_m = h_ft * FT
    H = R0_M * h_m / (R0_M + h_m)
    bases = torch.tensor(_H_BASE, dtype=dt, device=dev)
    i = torch.searchsorted(bases[1:].contiguous(), H.detach().contiguous(), right=True)
    Hb = bases[i]
    Tb = torch.tensor(_T_BASE, dtype=dt, device=dev)[i]
    L = torch.tensor(_LAPSE, dtype=dt, device=dev)[i]
    Pb = torch.tensor(_P_BASE, dtype=dt, device=dev)[i]
    T = Tb + L * (H - Hb)
    isothermal = L == 0.0
    L_safe = torch.where(isothermal, torch.ones_like(L), L)
    p_gradient = Pb * (Tb / T) ** (G0 * M_AIR / (R_STAR * L_safe))
    p_isothermal = Pb * torch.exp(-G0 * M_AIR * (H - Hb) / (R_STAR * Tb))
    P = torch.where(isothermal, p_isothermal, p_gradient)
    rho = P / (R_AIR * T)
    a = torch.sqrt(GAMMA * R_AIR * T)
    return Atmosphere(rho * KG_M3_TO_SLUG_FT3, P * PA_TO_PSF, T * 1.8, a / FT)


def density(h_ft: torch.Tensor) -> torch.Tensor:
    """Air density in slug/ft^3 at geometric altitude ``h_ft`` (ft)."""
    return atmosphere(h_ft).rho


def check_altitude(h_ft: float) -> float:
    """Raise a clear error if ``h_ft`` is outside the atmosphere model."""
    lo, hi = ALTITUDE_RANGE_FT
    if not (lo <= h_ft <= hi):
        raise ValueError(
            f"altitude {h_ft!r} ft is outside the standard atmosphere model [{lo:.0f}, {hi:.0f}] ft"
        )
    return float(h_ft)
