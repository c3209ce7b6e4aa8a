"""Contracts of the aerodynamic table lookup and coefficient build-up (``docs/MODEL.md`` section 2).

Oracles: the left/right mirror symmetry of a symmetric airframe, the raw JSON columns read here
by name (so a column-order slip in the code shows up), and linear interpolation by hand.
"""

from __future__ import annotations

import json
import math
from importlib import resources

import pytest
import torch

from harv_torchrl.dynamics import DEG, aero, default_params, state_derivative
from harv_torchrl.dynamics.aero import interpolate_table

PARAMS = default_params()
RAW = json.loads(resources.files("harv_torchrl.data").joinpath("harv_aero.json").read_text())
COLS = RAW["columns"]
BREAKPOINTS_DEG = RAW["alpha_deg"]

# Dense alpha sweep over the data range, breakpoints included (-14, -13, ..., 90 deg).
ALPHA_SWEEP = torch.arange(-14.0, 90.5, 1.0, dtype=torch.float64) * DEG
# Where every stabilator side-force and yaw column is an exact mirror (cy_der = -cy_del,
# cn_der = -cn_del) at both ends of each interval: -14..38 deg. Above, cn_der != -cn_del from
# 42 deg on (see the high-alpha contract below) and cy differs by 1e-10 at 78 deg (rounding).
MIRRORED_SWEEP = torch.arange(-14.0, 38.5, 1.0, dtype=torch.float64) * DEG


def symmetric_state(
    alpha: torch.Tensor, q: float = 0.2, gamma: float = -0.3, V: float = 400.0, h: float = 15_000.0
) -> torch.Tensor:
    """Wings-level body states with beta = p = r = 0: velocity in the x-z plane and attitude a
    pure pitch rotation theta = alpha + gamma (quaternion (cos(theta/2), 0, sin(theta/2), 0))."""
    theta = alpha + gamma
    z = torch.zeros_like(alpha)
    return torch.stack(
        (
            V * torch.cos(alpha),
            z,
            V * torch.sin(alpha),
            z,
            z + q,
            z,
            torch.cos(theta / 2),
            z,
            torch.sin(theta / 2),
            z,
            z,
            z,
            z + h,
        ),
        dim=-1,
    )


def coefficients_at(alpha, beta=0.0, V=400.0, omega=(0.0, 0.0, 0.0), surfaces=(0.0, 0.0, 0.0)):
    alpha = torch.as_tensor(alpha, dtype=torch.float64)

    def f(v):
        v = torch.as_tensor(v, dtype=torch.float64)
        return v.expand(alpha.shape + v.shape)

    return aero.coefficients(alpha, f(beta), f(V), f(omega), f(surfaces), PARAMS)


def controls(de_deg: float, n: int, thrust: float = 5_000.0) -> torch.Tensor:
    return torch.tensor([de_deg * DEG, 0.0, 0.0, thrust], dtype=torch.float64).expand(n, 4)


def test_table_columns_mirror_where_expected():
    # The premise of the symmetric-flight contracts: a rolling moment from the left stabilator is
    # the negative of the right one at every alpha; side force and yaw mirror up to 38 deg.
    assert all(a == -b for a, b in zip(COLS["croll_del"], COLS["croll_der"]))
    upto_38 = [i for i, a in enumerate(BREAKPOINTS_DEG) if a <= 38.0]
    for name in ("cy", "cn"):
        assert all(COLS[f"{name}_del"][i] == -COLS[f"{name}_der"][i] for i in upto_38)


def test_symmetric_flight_with_neutral_stabilator_has_zero_lateral_coefficients():
    c = coefficients_at(ALPHA_SWEEP, omega=(0.0, 0.3, 0.0))
    zero = torch.zeros_like(ALPHA_SWEEP)
    # Every lateral term is (column) * (beta, p, r, da, de, de, dr) with all inputs 0: exactly 0.
    for coeff in (c.CY, c.Cl, c.Cn):
        torch.testing.assert_close(coeff, zero, rtol=0.0, atol=0.0)
    qbar = torch.full_like(ALPHA_SWEEP, 150.0)
    f = aero.loads(c, ALPHA_SWEEP, qbar, PARAMS)
    torch.testing.assert_close(f.Y, zero, rtol=0.0, atol=0.0)
    torch.testing.assert_close(f.moments[..., 0], zero, rtol=0.0, atol=0.0)  # l = qSb*Cl + zref*Y
    torch.testing.assert_close(f.moments[..., 2], zero, rtol=0.0, atol=0.0)  # n = qSb*Cn - xref*Y


def test_symmetric_flight_with_neutral_stabilator_stays_in_the_symmetry_plane():
    x = symmetric_state(ALPHA_SWEEP)
    dx = state_derivative(x, controls(0.0, len(ALPHA_SWEEP)), PARAMS)
    zero = torch.zeros_like(ALPHA_SWEEP)
    # vdot = Y/m + g*2(e2 e3 + e0 e1) - (r u - p w) = 0; pdot, rdot have l = n = 0 and every
    # inertial coupling term carries p or r; e1dot = (e0 p + e2 r - e3 q)/2 = 0,
    # e3dot = (e0 r + e1 q - e2 p)/2 = 0; the east rate is 2(e1 e2 + e0 e3) u + ... = 0.
    for i, name in (
        (1, "vdot"),
        (3, "pdot"),
        (5, "rdot"),
        (7, "e1dot"),
        (9, "e3dot"),
        (11, "east_dot"),
    ):
        torch.testing.assert_close(dx[..., i], zero, rtol=0.0, atol=0.0, msg=name)
    assert torch.all(dx[..., 4] != 0)  # the pitch dynamics are not trivially zero


@pytest.mark.parametrize("de_deg", [-25.0, 10.0])
def test_symmetric_stabilator_rolling_moment_cancels_at_every_alpha(de_deg):
    # del = der = de and croll_der = -croll_del at every breakpoint; linear interpolation is
    # odd-symmetric in IEEE arithmetic (-lo + f*(-(hi - lo)) = -(lo + f*(hi - lo))), so
    # de*croll_del(alpha) + de*croll_der(alpha) is exactly 0.
    c = coefficients_at(ALPHA_SWEEP, surfaces=(de_deg * DEG, 0.0, 0.0))
    torch.testing.assert_close(c.Cl, torch.zeros_like(c.Cl), rtol=0.0, atol=0.0)


@pytest.mark.parametrize("de_deg", [-25.0, 10.0])
def test_symmetric_flight_with_deflected_stabilator_has_zero_lateral_loads_up_to_38_deg(de_deg):
    # The stabilator side-force/yaw columns are antisymmetric (cy_der = -cy_del, cn_der = -cn_del)
    # up to 38 deg: a deflected symmetric stabilator cancels only because del = der = de.
    n = len(MIRRORED_SWEEP)
    c = coefficients_at(MIRRORED_SWEEP, surfaces=(de_deg * DEG, 0.0, 0.0))
    for coeff in (c.CY, c.Cl, c.Cn):
        torch.testing.assert_close(coeff, torch.zeros(n, dtype=torch.float64), rtol=0.0, atol=0.0)
    dx = state_derivative(symmetric_state(MIRRORED_SWEEP), controls(de_deg, n), PARAMS)
    for i in (1, 3, 5):  # vdot, pdot, rdot
        torch.testing.assert_close(
            dx[..., i], torch.zeros(n, dtype=torch.float64), rtol=0.0, atol=0.0
        )


def test_symmetric_stabilator_yaw_above_38_deg_is_the_tables_left_right_sum():
    # Above 38 deg the data's cn_der is not -cn_del (the source table, aero_lookup.m, has it so):
    # at alpha = 50 deg, cn_del = -4.53709e-4 and cn_der = +7.57910e-4 per deg, so a symmetric
    # de = -25 deg gives Cn = -25*(-4.53709e-4 + 7.57910e-4) = -25*3.04201e-4 = -7.605025e-3.
    # This pins that asymmetry: the pro-spin stabilator yaws the aircraft.
    i = BREAKPOINTS_DEG.index(50.0)
    expected = -25.0 * (COLS["cn_del"][i] + COLS["cn_der"][i])
    assert expected == pytest.approx(-7.605025e-3, rel=1e-12)
    c = coefficients_at(
        torch.tensor(50.0 * DEG, dtype=torch.float64), surfaces=(-25.0 * DEG, 0.0, 0.0)
    )
    assert c.Cn.item() == pytest.approx(expected, rel=1e-12)
    assert c.Cl.item() == 0.0


def test_each_input_scales_its_own_table_column():
    # At the 2 deg breakpoint each input alone gives (column at 2 deg) * (input in degrees), or for
    # rates (column) * (b/2V or cbar/2V) * 57.29578 * rate. Columns are looked up by name.
    i = BREAKPOINTS_DEG.index(2.0)
    col = {k: v[i] for k, v in COLS.items()}
    a, V = 2.0 * DEG, 400.0
    kb = 37.4 / (2 * V) * (180.0 / math.pi)  # b = 37.4 ft
    kq = 11.52 / (2 * V) * (180.0 / math.pi)  # cbar = 11.52 ft
    rel = 1e-12

    c = coefficients_at(a, beta=5.0 * DEG, V=V)
    assert c.CY.item() == pytest.approx(5.0 * col["cy_b"], rel=rel)
    assert c.Cl.item() == pytest.approx(5.0 * col["croll_b"], rel=rel)
    assert c.Cn.item() == pytest.approx(5.0 * col["cn_b"], rel=rel)

    c = coefficients_at(a, V=V, omega=(0.4, 0.0, 0.0))
    assert c.CY.item() == pytest.approx(kb * 0.4 * col["cy_p"], rel=rel)
    assert c.Cl.item() == pytest.approx(kb * 0.4 * col["croll_p"], rel=rel)
    assert c.Cn.item() == pytest.approx(kb * 0.4 * col["cn_p"], rel=rel)

    c = coefficients_at(a, V=V, omega=(0.0, 0.0, -0.7))
    assert c.CY.item() == pytest.approx(kb * -0.7 * col["cy_r"], rel=rel)
    assert c.Cl.item() == pytest.approx(kb * -0.7 * col["croll_r"], rel=rel)
    assert c.Cn.item() == pytest.approx(kb * -0.7 * col["cn_r"], rel=rel)

    c = coefficients_at(a, V=V, omega=(0.0, 0.3, 0.0))
    assert c.CD.item() == pytest.approx(col["cd0"] + kq * 0.3 * col["cd_q"], rel=rel)
    assert c.CL.item() == pytest.approx(col["clift0"] + kq * 0.3 * col["clift_q"], rel=rel)
    assert c.Cm.item() == pytest.approx(col["cm0"] + kq * 0.3 * col["cm_q"], rel=rel)

    c = coefficients_at(a, V=V, surfaces=(0.0, 10.0 * DEG, 0.0))
    assert c.CY.item() == pytest.approx(10.0 * col["cy_da"], rel=rel)
    assert c.Cl.item() == pytest.approx(10.0 * col["croll_da"], rel=rel)
    assert c.Cn.item() == pytest.approx(10.0 * col["cn_da"], rel=rel)

    c = coefficients_at(a, V=V, surfaces=(0.0, 0.0, -20.0 * DEG))
    assert c.CY.item() == pytest.approx(-20.0 * col["cy_dr"], rel=rel)
    assert c.Cl.item() == pytest.approx(-20.0 * col["croll_dr"], rel=rel)
    assert c.Cn.item() == pytest.approx(-20.0 * col["cn_dr"], rel=rel)

    c = coefficients_at(a, V=V, surfaces=(-10.0 * DEG, 0.0, 0.0))
    assert c.CD.item() == pytest.approx(
        col["cd0"] - 10.0 * (col["cd_del"] + col["cd_der"]), rel=rel
    )
    assert c.CL.item() == pytest.approx(
        col["clift0"] - 10.0 * (col["clift_del"] + col["clift_der"]), rel=rel
    )
    assert c.Cm.item() == pytest.approx(
        col["cm0"] - 10.0 * (col["cm_del"] + col["cm_der"]), rel=rel
    )


def test_table_interpolation_hits_breakpoint_values():
    # alpha = bp*DEG and back to degrees is not exact in binary (|error| <= 7e-15 deg); the
    # steepest column (clift0) changes by < 0.5 per 4 deg, so the lookup may miss a row by
    # < 7e-15*0.125 = 9e-16.
    alpha = PARAMS.alpha_deg * DEG
    torch.testing.assert_close(interpolate_table(alpha, PARAMS), PARAMS.table, rtol=0.0, atol=1e-15)
    raw_rows = torch.tensor(list(COLS.values()), dtype=torch.float64).T
    torch.testing.assert_close(PARAMS.table, raw_rows, rtol=0.0, atol=0.0)


@pytest.mark.parametrize("fraction", [0.1, 0.25, 0.5, 0.9])
def test_table_interpolation_is_linear_between_breakpoints(fraction):
    # At bp_i + fraction*4 deg the value is row_i + fraction*(row_{i+1} - row_i); at the midpoint
    # that is the mean of the neighbouring rows.
    lo, hi = PARAMS.table[:-1], PARAMS.table[1:]
    alpha = (PARAMS.alpha_deg[:-1] + 4.0 * fraction) * DEG
    expected = lo + fraction * (hi - lo)
    torch.testing.assert_close(interpolate_table(alpha, PARAMS), expected, rtol=0.0, atol=1e-14)
    if fraction == 0.5:
        torch.testing.assert_close(
            interpolate_table(alpha, PARAMS), 0.5 * (lo + hi), rtol=0.0, atol=1e-14
        )


def test_table_values_are_held_outside_the_data_range():
    alpha = torch.tensor([-40.0, -14.5, 90.5, 120.0], dtype=torch.float64, requires_grad=True)
    c = interpolate_table(alpha * DEG, PARAMS)
    first, last = PARAMS.table[0], PARAMS.table[-1]
    torch.testing.assert_close(c[0].detach(), first, rtol=0.0, atol=0.0)
    torch.testing.assert_close(c[1].detach(), first, rtol=0.0, atol=0.0)
    # lo + 1.0*(hi - lo) can differ from hi in the last bit.
    torch.testing.assert_close(c[2].detach(), last, rtol=0.0, atol=1e-16)
    torch.testing.assert_close(c[3].detach(), last, rtol=0.0, atol=1e-16)
    (grad,) = torch.autograd.grad(c.sum(), alpha)
    torch.testing.assert_close(grad, torch.zeros_like(grad), rtol=0.0, atol=0.0)


def test_moment_reference_offset_is_one_lever_arm_for_all_three_axes():
    # Moments about the cg = moments about the reference point + r x F, with F the body-axis
    # aero force (X, Y, Z) = (-D cos(a) + L sin(a), Y, -D sin(a) - L cos(a)) and one lever arm r.
    # docs/MODEL.md's l += zref*Y, n -= xref*Y and m's offset terms all follow from
    # r = (-xref, 0, -zref):
    #   r x F = (-rz*Y, rz*X - rx*Z, rx*Y) = (zref*Y, -zref*X + xref*Z, -xref*Y).
    alpha = torch.tensor([5.0, 33.0, 71.0], dtype=torch.float64) * DEG
    c = coefficients_at(
        alpha, beta=6.0 * DEG, omega=(0.3, -0.2, 0.5), surfaces=(-5.0 * DEG, 8.0 * DEG, -12.0 * DEG)
    )
    qbar = torch.tensor([120.0, 60.0, 25.0], dtype=torch.float64)
    f = aero.loads(c, alpha, qbar, PARAMS)
    qS = qbar * 400.0  # S = 400 ft^2
    about_ref = torch.stack((qS * 37.4 * c.Cl, qS * 11.52 * c.Cm, qS * 37.4 * c.Cn), dim=-1)
    ca, sa = torch.cos(alpha), torch.sin(alpha)
    force = torch.stack((-f.D * ca + f.L * sa, f.Y, -f.D * sa - f.L * ca), dim=-1)
    # xref = 0.19584 ft, zref = -0.449 ft
    lever = torch.tensor([-0.19584, 0.0, 0.449], dtype=torch.float64)
    transfer = torch.linalg.cross(lever.expand_as(force), force)
    assert torch.all(transfer.abs() > 1.0)  # every axis gets a non-trivial offset moment here
    torch.testing.assert_close(f.moments - about_ref, transfer, rtol=1e-9, atol=1e-6)
