"""Contracts of trim, spin equilibria and linearization (autograd Levenberg-Marquardt, float64)."""

from __future__ import annotations

import math

import pytest
import torch

from harv_torchrl.analysis import TrimError, linearize, spin_equilibrium, trim_level
from harv_torchrl.dynamics import (
    DEG,
    default_params,
    state_derivative,
    wind_axis_derivatives,
    wind_to_body,
)
from harv_torchrl.dynamics.atmosphere import density


@pytest.fixture(scope="module")
def level():
    return trim_level(600.0, 15_000.0)


@pytest.fixture(scope="module")
def spin():
    return spin_equilibrium(-25.0 * DEG)


def test_level_trim_has_derivative_below_1e9_in_both_forms(level):
    s, c = level.state, level.controls
    assert level.residual < 1e-9
    # The same point in the body-axis (quaternion) form: velocity and rate derivatives vanish too.
    xw = torch.tensor([s["V"], s["alpha"], 0, 0, 0, 0, 0, 0, 0, 15_000.0], dtype=torch.float64)
    u = torch.tensor([c["de"], 0, 0, c["thrust"]], dtype=torch.float64)
    dx = state_derivative(wind_to_body(xw), u, default_params())
    assert dx[:6].abs().max() < 1e-9


def test_level_trim_is_physically_plausible(level):
    # Lift balances weight: CL = m g / (qbar S) = 1111.74*32.174 / (0.5*rho*600^2*400) ~ 0.31,
    # so alpha is a few degrees, the stabilator is small and thrust is positive.
    assert 0.0 < level.state["alpha"] < 10 * DEG
    assert abs(level.controls["de"]) < 5 * DEG
    assert level.controls["thrust"] > 0
    assert level.state["beta"] == 0 and level.state["mu"] == 0


def test_level_trim_modes_include_stable_short_period_and_phugoid(level):
    names = {m.name: m for m in level.modes}
    sp, ph = names["short period"], names["phugoid"]
    assert sp.stable and ph.stable
    # Short period is fast and well damped, the phugoid slow and lightly damped.
    assert sp.natural_frequency > 10 * ph.natural_frequency
    assert sp.damping_ratio > ph.damping_ratio
    assert len(level.eigenvalues) == 8


def test_spin_equilibrium_near_s0_is_a_steady_spin(spin):
    s = spin.state
    assert spin.residual < 1e-9
    omega = math.sqrt(s["p"] ** 2 + s["q"] ** 2 + s["r"] ** 2)
    assert s["alpha"] > 60 * DEG and omega > 1.0 and s["gamma"] < -80 * DEG


def test_spin_equilibrium_is_oscillatory_unstable(spin):
    # docs/MODEL.md section 5: s0 is a point on an oscillation about an unstable equilibrium.
    unstable = [m for m in spin.modes if not m.stable]
    assert unstable and any(m.period_s is not None for m in unstable)


def test_linearization_matches_finite_differences(spin):
    x8 = torch.tensor(list(spin.state.values()), dtype=torch.float64)
    u = torch.tensor(list(spin.controls.values()), dtype=torch.float64)
    A, B = linearize(x8, u, 15_000.0)
    rho = density(torch.tensor(15_000.0, dtype=torch.float64))

    def f(x, uu):
        full = torch.cat((x, torch.zeros(2, dtype=torch.float64)))
        return wind_axis_derivatives(full, uu, rho=rho)[:8]

    eps = 1e-6
    for j in (0, 1, 5, 6):
        e = torch.zeros(8, dtype=torch.float64)
        e[j] = eps
        fd = (f(x8 + e, u) - f(x8 - e, u)) / (2 * eps)
        torch.testing.assert_close(A[:, j], fd, rtol=1e-6, atol=1e-8)
    e = torch.zeros(4, dtype=torch.float64)
    e[0] = eps
    torch.testing.assert_close(
        B[:, 0], (f(x8, u + e) - f(x8, u - e)) / (2 * eps), rtol=1e-6, atol=1e-8
    )


@pytest.mark.parametrize(
    ("call", "needle"),
    [
        (lambda: trim_level(0.0, 10_000.0), "speed"),
        (lambda: trim_level(-5.0, 10_000.0), "-5.0"),
        (lambda: trim_level(500.0, 1e7), "10000000.0"),
        (lambda: trim_level(float("nan"), 1000.0), "nan"),
        (lambda: spin_equilibrium(float("inf")), "de"),
    ],
)
def test_bad_input_is_a_clear_error(call, needle):
    with pytest.raises(ValueError, match=needle):
        call()


def test_a_trim_that_cannot_converge_raises_trim_error():
    # At 40 ft/s the lift needed exceeds anything the data gives below 90 deg alpha.
    with pytest.raises(TrimError, match="40"):
        trim_level(40.0, 10_000.0)
