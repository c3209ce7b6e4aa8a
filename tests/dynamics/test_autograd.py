"""Gradient contracts: the plant is differentiable end to end (float64 ``gradcheck``), and a few
Jacobian entries have closed forms.

The generic state sits away from every kink of the model: alpha = 23 deg is between table
breakpoints (22, 26 deg), h = 15,000 ft is inside the troposphere layer, V >> 1 ft/s (the rate
terms' floor), and no surface is at a limit.
"""

from __future__ import annotations

import torch
from torch.autograd import gradcheck

from harv_torchrl.dynamics import (
    DEG,
    default_params,
    plant_step,
    state_derivative,
    wind_to_body,
)

PARAMS = default_params()


def generic_state() -> torch.Tensor:
    xw = torch.tensor(
        [[420.0, 23.0 * DEG, 4.0 * DEG, 0.3, -0.2, 0.45, 0.35, -0.25, 0.8, 15_000.0]],
        dtype=torch.float64,
    )
    return wind_to_body(xw)


def generic_controls() -> torch.Tensor:
    return torch.tensor([[-7.0 * DEG, 3.0 * DEG, -5.0 * DEG, 6_000.0]], dtype=torch.float64)


def test_state_derivative_gradients_match_finite_differences_in_the_state():
    u = generic_controls()
    x = generic_state().requires_grad_(True)
    assert gradcheck(
        lambda x_: state_derivative(x_, u, PARAMS), (x,), eps=1e-6, atol=1e-6, rtol=1e-5
    )


def test_state_derivative_gradients_match_finite_differences_in_the_controls():
    x = generic_state()
    u = generic_controls().requires_grad_(True)
    assert gradcheck(
        lambda u_: state_derivative(x, u_, PARAMS), (u,), eps=1e-6, atol=1e-6, rtol=1e-5
    )


def test_rk4_plant_step_gradients_match_finite_differences():
    x = generic_state().requires_grad_(True)
    u = generic_controls().requires_grad_(True)
    assert gradcheck(
        lambda x_, u_: plant_step(x_, u_, PARAMS, 0.01), (x, u), eps=1e-6, atol=1e-6, rtol=1e-5
    )


def test_thrust_enters_only_the_body_x_acceleration_at_one_over_mass():
    # Thrust acts along body x: d(udot)/dT = 1/m = 1/1111.74 = 8.99490e-4 (ft/s^2)/lbf, and it
    # has no moment arm, so no other derivative depends on T.
    x = generic_state()
    jac = torch.autograd.functional.jacobian(
        lambda u_: state_derivative(x, u_, PARAMS), generic_controls()
    )[0, :, 0, 3]
    expected = torch.zeros(13, dtype=torch.float64)
    expected[0] = 1.0 / 1111.74
    torch.testing.assert_close(jac, expected, rtol=1e-12, atol=1e-18)


def test_position_does_not_feed_back_except_through_altitude():
    # Flat earth, still air: north and east never enter the derivative; altitude does (density).
    x = generic_state()
    jac = torch.autograd.functional.jacobian(
        lambda x_: state_derivative(x_, generic_controls(), PARAMS), x
    )[0, :, 0, :]
    torch.testing.assert_close(
        jac[:, 10:12], torch.zeros(13, 2, dtype=torch.float64), rtol=0.0, atol=0.0
    )
    assert jac[0, 12].item() != 0.0


def test_gradients_flow_through_a_multi_step_rollout():
    # d x(T) / d de over 50 RK4 steps (0.5 s): finite, non-zero, and equal to a central difference.
    x0 = generic_state()

    def rollout(de):
        u = torch.cat((de.reshape(1, 1), generic_controls()[:, 1:]), dim=-1)
        x = x0
        for _ in range(50):
            x = plant_step(x, u, PARAMS, 0.01)
        return x[0, 4]  # q after 0.5 s

    de = torch.tensor(-7.0 * DEG, dtype=torch.float64, requires_grad=True)
    (grad,) = torch.autograd.grad(rollout(de), de)
    with torch.no_grad():
        h = 1e-6
        fd = (rollout(de + h) - rollout(de - h)) / (2 * h)
    assert torch.isfinite(grad) and grad.abs() > 1e-3
    torch.testing.assert_close(grad, fd, rtol=1e-5, atol=0.0)
