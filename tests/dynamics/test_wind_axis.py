"""Contracts tying the paper's wind-axis equations to the quaternion (body-axis) plant.

The check ``docs/MODEL.md`` section 4 describes: map a body state to wind axes with
``body_to_wind`` and push the body-state derivative through that map (a Jacobian-vector
product); the result must be the wind-axis derivative ``wind_axis_derivatives`` gives at the
mapped state. Any sign slip in
either form, in the frame conversions or in the force resolution shows up here.
"""

from __future__ import annotations

import math

import pytest
import torch
from torch.func import jvp

from harv_torchrl.dynamics import (
    DEG,
    IDLE_THRUST_LBF,
    body_to_wind,
    default_params,
    flight_outputs,
    plant_step,
    state_derivative,
    wind_axis_derivatives,
    wind_to_body,
)
from harv_torchrl.dynamics import quaternion as quat_

from ._states import random_wind_states as _random_wind_states

# torch's first forward-mode call loads its jvp decompositions through torch.jit.script, which
# warns that TorchScript is deprecated; that is torch's own business, not the plant's.
pytestmark = pytest.mark.filterwarnings(
    "ignore:`torch.jit.script` is deprecated:DeprecationWarning"
)

PARAMS = default_params()
N = 64


def random_wind_states(n: int = N, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Non-singular wind states (|beta| < 60 deg, |gamma| < 80 deg) and controls, float64."""
    return _random_wind_states(n, seed)


def test_wind_to_body_and_back_is_the_identity():
    xw, _ = random_wind_states()
    x = wind_to_body(xw, north=120.0, east=-40.0)
    torch.testing.assert_close(
        torch.linalg.vector_norm(x[..., 6:10], dim=-1),
        torch.ones(N, dtype=torch.float64),
        rtol=0.0,
        atol=1e-15,
    )
    torch.testing.assert_close(x[..., 10], torch.full((N,), 120.0, dtype=torch.float64))
    torch.testing.assert_close(x[..., 11], torch.full((N,), -40.0, dtype=torch.float64))
    # Angles are drawn inside (-pi, pi], so atan2 returns them without wrapping.
    torch.testing.assert_close(body_to_wind(x), xw, rtol=1e-12, atol=1e-12)


def test_body_to_wind_and_back_is_the_identity():
    xw, _ = random_wind_states(seed=1)
    x = wind_to_body(xw)
    torch.testing.assert_close(wind_to_body(body_to_wind(x)), x, rtol=1e-12, atol=1e-12)


def test_wind_axis_velocity_is_along_the_flight_path():
    # v_ned = V (cos(gamma) cos(chi), cos(gamma) sin(chi), -sin(gamma)): the definition of
    # gamma and chi, independent of mu, alpha and beta.
    xw, _ = random_wind_states(seed=2)
    x = wind_to_body(xw)
    v_ned = (quat_.to_dcm(x[..., 6:10]) @ x[..., 0:3].unsqueeze(-1)).squeeze(-1)
    V, gam, chi = xw[..., 0], xw[..., 7], xw[..., 8]
    expected = V.unsqueeze(-1) * torch.stack(
        (torch.cos(gam) * torch.cos(chi), torch.cos(gam) * torch.sin(chi), -torch.sin(gam)), -1
    )
    torch.testing.assert_close(v_ned, expected, rtol=0.0, atol=1e-10)


def test_quaternion_and_wind_axis_forms_give_the_same_motion():
    xw, u = random_wind_states(seed=3)
    x = wind_to_body(xw)
    xdot = state_derivative(x, u, PARAMS)
    xw_mapped, xw_dot_from_body = jvp(body_to_wind, (x,), (xdot,))
    xw_dot = wind_axis_derivatives(xw_mapped, u, PARAMS)
    # Per component, relative to that component's largest magnitude over the batch (some entries
    # are near zero). Both sides are float64 evaluations of the same physics: observed ~1e-13.
    scale = xw_dot.abs().amax(dim=0)
    err = (xw_dot_from_body - xw_dot).abs().amax(dim=0) / scale
    assert torch.all(err < 1e-9), err
    # The comparison is not vacuous: the wind-axis rates are O(1) and move.
    assert torch.all(scale > 1e-2)


def test_quaternion_and_wind_axis_forms_agree_in_the_principal_axis_variant():
    params = default_params(principal_axes=True)
    xw, u = random_wind_states(n=16, seed=4)
    x = wind_to_body(xw)
    xw_mapped, xw_dot_from_body = jvp(body_to_wind, (x,), (state_derivative(x, u, params),))
    xw_dot = wind_axis_derivatives(xw_mapped, u, params)
    err = (xw_dot_from_body - xw_dot).abs().amax(dim=0) / xw_dot.abs().amax(dim=0)
    assert torch.all(err < 1e-9), err


def vertical_descent_state() -> torch.Tensor:
    """A flat-spin-like body state whose velocity points straight down in NED (gamma = -90 deg):
    alpha near 80 deg, spinning at r = -1.4 rad/s, with the body velocity C^T (0, 0, V)."""
    theta = torch.tensor(-10.0 * DEG, dtype=torch.float64)
    e = quat_.from_euler(
        torch.tensor(0.2, dtype=torch.float64), theta, torch.tensor(0.7, dtype=torch.float64)
    )
    v_body = quat_.to_dcm(e).transpose(-1, -2) @ torch.tensor(
        [0.0, 0.0, 210.0], dtype=torch.float64
    )
    return torch.cat(
        (
            v_body,
            torch.tensor([-0.6, 0.18, -1.4], dtype=torch.float64),
            e,
            torch.tensor([0.0, 0.0, 15_000.0], dtype=torch.float64),
        )
    ).unsqueeze(0)


def test_quaternion_plant_is_finite_at_a_vertical_flight_path():
    x = vertical_descent_state()
    gamma = flight_outputs(x)[..., 7]
    torch.testing.assert_close(gamma, torch.full_like(gamma, -math.pi / 2), rtol=0.0, atol=1e-12)
    u = torch.tensor([[-25.0 * DEG, 0.0, 0.0, IDLE_THRUST_LBF]], dtype=torch.float64)
    assert torch.all(torch.isfinite(state_derivative(x, u, PARAMS)))
    with torch.no_grad():
        for _ in range(50):
            x = plant_step(x, u, PARAMS, 0.01)
            assert torch.all(torch.isfinite(x))
    torch.testing.assert_close(
        torch.linalg.vector_norm(x[..., 6:10], dim=-1),
        torch.ones(1, dtype=torch.float64),
        rtol=0.0,
        atol=1e-15,
    )
