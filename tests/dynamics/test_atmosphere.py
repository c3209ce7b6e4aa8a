"""Contracts of the U.S. Standard Atmosphere 1976 model (``harv_torchrl.dynamics.atmosphere``).

Oracles are the standard's tabulated values (NOAA-S/T 76-1562, Tables I and 4) and its closed-form
hydrostatic laws, evaluated here with plain Python floats. Unit conversions are written out with
independent constants (1 slug/ft^3 = 515.378818 kg/m^3, 1 lbf/ft^2 = 47.880259 Pa, 1 R = 1/1.8 K).
"""

from __future__ import annotations

import math
import re

import pytest
import torch

from harv_torchrl.dynamics import ALTITUDE_RANGE_FT, atmosphere, density
from harv_torchrl.dynamics.atmosphere import check_altitude

KG_M3_PER_SLUG_FT3 = 515.378818
PA_PER_PSF = 47.880259
M_PER_FT = 0.3048
R0 = 6_356_766.0  # m, the standard's effective Earth radius for geopotential height


def geometric_ft(geopotential_m: float) -> float:
    """Geometric altitude (ft) of a geopotential height (m): z = r0*H/(r0 - H)."""
    return R0 * geopotential_m / (R0 - geopotential_m) / M_PER_FT


def at(h_ft: float):
    return atmosphere(torch.tensor(h_ft, dtype=torch.float64))


def test_sea_level_matches_the_standard():
    air = at(0.0)
    # rho0 = 1.2250 kg/m^3 / 515.378818 = 0.0023769 slug/ft^3
    assert air.rho.item() == pytest.approx(0.0023769, rel=2e-5)
    assert air.rho.item() * KG_M3_PER_SLUG_FT3 == pytest.approx(1.2250, rel=2e-5)
    # T0 = 288.15 K * 1.8 = 518.67 R
    assert air.temperature.item() == pytest.approx(518.67, rel=1e-12)
    # p0 = 101325 Pa / 47.880259 = 2116.22 lbf/ft^2
    assert air.pressure.item() == pytest.approx(2116.22, rel=2e-6)
    # a0 = sqrt(1.4 * 287.053 J/(kg K) * 288.15 K) = 340.294 m/s = 1116.45 ft/s
    assert air.sound_speed.item() == pytest.approx(1116.45, rel=5e-6)


def test_tropopause_at_11_km_geopotential_matches_the_standard():
    # H = 11,000 m geopotential -> z = 6356766*11000/(6356766 - 11000) = 11,019.07 m = 36,151.8 ft
    h = geometric_ft(11_000.0)
    assert h == pytest.approx(36_151.8, abs=0.1)
    air = at(h)
    # T = 288.15 - 0.0065*11000 = 216.65 K
    assert air.temperature.item() / 1.8 == pytest.approx(216.65, rel=1e-9)
    # p = 22,632 Pa (Table I: 2.2632E+04)
    assert air.pressure.item() * PA_PER_PSF == pytest.approx(22_632.0, rel=1e-5)
    # rho = p/(R*T) = 22632.06/(287.053*216.65) = 0.36392 kg/m^3
    assert air.rho.item() * KG_M3_PER_SLUG_FT3 == pytest.approx(0.36392, rel=2e-5)


def test_troposphere_pressure_follows_the_gradient_law_in_closed_form():
    # p/p0 = (T/T0)^(g0*M0/(R*L)), exponent = 9.80665*0.0289644/(8.31432*0.0065) = 5.25588.
    # At z = 5 km geometric: H = 6356766*5000/(6356766 + 5000) = 4996.07 m,
    # T = 288.15 - 0.0065*4996.07 = 255.676 K, p = 101325*(255.676/288.15)^5.25588 = 54,048 Pa,
    # rho = 54048/(287.053*255.676) = 0.73643 kg/m^3 (Table I at 5 km: 5.4048E+04, 7.3643E-01).
    H = R0 * 5_000.0 / (R0 + 5_000.0)
    T = 288.15 - 0.0065 * H
    exponent = 9.80665 * 0.0289644 / (8.31432 * 0.0065)
    p_closed = 101_325.0 * (T / 288.15) ** exponent
    air = at(5_000.0 / M_PER_FT)
    assert air.temperature.item() / 1.8 == pytest.approx(T, rel=1e-12)
    assert air.pressure.item() * PA_PER_PSF == pytest.approx(p_closed, rel=1e-7)
    assert p_closed == pytest.approx(54_048.0, rel=1e-5)
    assert air.rho.item() * KG_M3_PER_SLUG_FT3 == pytest.approx(0.73643, rel=2e-5)


def test_lower_stratosphere_at_20_km_geopotential_matches_the_standard():
    # Isothermal layer: p = 22632.06*exp(-g0*M0*(20000 - 11000)/(R*216.65)) = 5474.9 Pa,
    # rho = 5474.89/(287.053*216.65) = 0.088035 kg/m^3 (Table I: 8.8035E-02).
    p_closed = 22_632.06 * math.exp(-9.80665 * 0.0289644 * 9_000.0 / (8.31432 * 216.65))
    air = at(geometric_ft(20_000.0))
    assert air.temperature.item() / 1.8 == pytest.approx(216.65, rel=1e-9)
    assert air.pressure.item() * PA_PER_PSF == pytest.approx(p_closed, rel=1e-6)
    assert air.rho.item() * KG_M3_PER_SLUG_FT3 == pytest.approx(0.088035, rel=2e-5)


def test_altitude_input_is_geometric_not_geopotential():
    # z = 20 km geometric is H = 6356766*20000/(6356766 + 20000) = 19,937.3 m geopotential, 62.7 m
    # below the 20 km geopotential point, so the isothermal law gives
    # rho = 0.088035*exp(g0*M0*62.7/(R*216.65)) = 0.088035*1.00989 = 0.088910 kg/m^3 (Table I at
    # 20 km: 8.8910E-02). Reading the input as geopotential would give 0.088035, 1% low.
    H = R0 * 20_000.0 / (R0 + 20_000.0)
    rho_closed = 0.088035 * math.exp(9.80665 * 0.0289644 * (20_000.0 - H) / (8.31432 * 216.65))
    rho = at(20_000.0 / M_PER_FT).rho.item() * KG_M3_PER_SLUG_FT3
    assert rho == pytest.approx(rho_closed, rel=2e-5)
    assert rho == pytest.approx(0.088910, rel=2e-5)


def test_pressure_and_temperature_are_continuous_across_layer_bases():
    for base_m in (11_000.0, 20_000.0, 32_000.0, 47_000.0, 51_000.0, 71_000.0):
        h = geometric_ft(base_m)
        below, above = at(h - 1e-6), at(h + 1e-6)
        assert above.pressure.item() == pytest.approx(below.pressure.item(), rel=1e-6), base_m
        assert above.temperature.item() == pytest.approx(below.temperature.item(), rel=1e-9)


def test_density_decreases_monotonically_with_altitude():
    lo, hi = ALTITUDE_RANGE_FT
    h = torch.linspace(lo, hi, 4001, dtype=torch.float64)
    rho = density(h)
    assert torch.all(rho > 0)
    assert torch.all(rho.diff() < 0)


@pytest.mark.parametrize("h_ft", [1.0e6, -2.0e4, float("nan")])
def test_check_altitude_rejects_out_of_range_values_by_name(h_ft):
    with pytest.raises(ValueError, match=re.escape(repr(h_ft))):
        check_altitude(h_ft)


def test_check_altitude_passes_in_range_values_through():
    assert check_altitude(15_000) == 15_000.0
    assert isinstance(check_altitude(15_000), float)


def test_density_gradient_is_finite_negative_and_matches_finite_differences():
    h = torch.tensor(
        [0.0, 15_000.0, geometric_ft(11_000.0), 60_000.0, 200_000.0],
        dtype=torch.float64,
        requires_grad=True,
    )
    (grad,) = torch.autograd.grad(density(h).sum(), h)
    assert torch.all(torch.isfinite(grad))
    assert torch.all(grad < 0)
    # Away from the tropopause (index 2, where d rho/dh jumps with the lapse rate), compare with
    # a central difference; step 0.01 ft, truncation error ~ (0.01/20000)^2 relative.
    with torch.no_grad():
        step = 0.01
        fd = (density(h + step) - density(h - step)) / (2 * step)
    keep = torch.tensor([0, 1, 3, 4])
    torch.testing.assert_close(grad[keep], fd[keep], rtol=1e-6, atol=0.0)
