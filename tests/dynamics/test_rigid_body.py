"""Contracts of the rigid-body equations with the aerodynamics switched off (rho = 0, T = 0).

With no air and no thrust the only external force is gravity through the cg, so the rotation is
torque-free (Euler's equations) and the cg falls freely. Oracles: conservation of rotational
kinetic energy E = w.I.w/2 and of the inertial angular momentum C(e) I w; the closed-form
precession of an axisymmetric body; free fall with acceleration g down in NED.

The inertia tensor in body axes (x-z plane of symmetry, Ixz = integral of x*z dm) is
    I = [[Ixx, 0, -Ixz], [0, Iyy, 0], [-Ixz, 0, Izz]].
"""

from __future__ import annotations

import math

import pytest
import torch

from harv_torchrl.dynamics import default_params, plant_step, state_derivative
from harv_torchrl.dynamics import quaternion as quat_

DT = 0.01
STEPS = 300  # 3 s
PARAMS = default_params()


def inertia(params) -> torch.Tensor:
    ixz = 0.0 if params.principal_axes else params.Ixz.item()
    return torch.tensor(
        [
            [params.Ixx.item(), 0.0, -ixz],
            [0.0, params.Iyy.item(), 0.0],
            [-ixz, 0.0, params.Izz.item()],
        ],
        dtype=torch.float64,
    )


def tumbling_states() -> torch.Tensor:
    """Three aircraft tumbling about all three axes at different attitudes and speeds."""
    x = torch.zeros(3, 13, dtype=torch.float64)
    x[:, 0:3] = torch.tensor([[300.0, 10.0, 40.0], [150.0, -30.0, 200.0], [500.0, 0.0, -20.0]])
    x[:, 3:6] = torch.tensor([[0.5, 0.3, -1.2], [2.0, 0.05, 0.1], [0.02, 1.0, 0.01]])
    x[:, 6:10] = quat_.from_euler(
        torch.tensor([0.3, 0.0, 1.0], dtype=torch.float64),
        torch.tensor([0.2, -0.5, 0.1], dtype=torch.float64),
        torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64),
    )
    x[:, 10:13] = torch.tensor(
        [[0.0, 0.0, 10_000.0], [100.0, -50.0, 20_000.0], [0.0, 0.0, 5_000.0]]
    )
    return x


def no_thrust(n: int) -> torch.Tensor:
    return torch.zeros(n, 4, dtype=torch.float64)


def integrate(x, params, steps=STEPS):
    with torch.no_grad():
        for _ in range(steps):
            x = plant_step(x, no_thrust(x.shape[0]), params, DT, rho=0.0)
    return x


def kinetic_energy(x, I):
    w = x[..., 3:6]
    return 0.5 * (w * (w @ I)).sum(-1)


def momentum_ned(x, I):
    return (quat_.to_dcm(x[..., 6:10]) @ (x[..., 3:6] @ I).unsqueeze(-1)).squeeze(-1)


@pytest.fixture(scope="module")
def tumble():
    """(initial, after 3 s) of a torque-free RK4 run at dt = 0.01 s, shared by the tests below."""
    x0 = tumbling_states()
    return x0, integrate(x0, PARAMS)


@pytest.mark.parametrize("principal_axes", [False, True])
def test_torque_free_euler_equations_hold_instantaneously(principal_axes):
    # I wdot = -w x (I w) with M = 0, hence dE/dt = w.I.wdot = 0.
    params = default_params(principal_axes=principal_axes)
    I = inertia(params)
    x = tumbling_states()
    wdot = state_derivative(x, no_thrust(3), params, rho=0.0)[..., 3:6]
    w = x[..., 3:6]
    Iw = w @ I
    torch.testing.assert_close(wdot @ I, -torch.linalg.cross(w, Iw), rtol=1e-12, atol=1e-9)
    power = (w * (wdot @ I)).sum(-1)
    assert torch.all(power.abs() <= 1e-12 * (Iw * w).sum(-1))


def test_torque_free_rotation_conserves_kinetic_energy(tumble):
    # RK4 on a smooth quadratic invariant at w*dt <= 0.02: drift O(300*(w dt)^5) << 1e-9.
    x0, x1 = tumble
    I = inertia(PARAMS)
    E0, E1 = kinetic_energy(x0, I), kinetic_energy(x1, I)
    torch.testing.assert_close(E1, E0, rtol=1e-9, atol=0.0)


def test_torque_free_rotation_conserves_angular_momentum_magnitude(tumble):
    x0, x1 = tumble
    I = inertia(PARAMS)
    H0 = torch.linalg.vector_norm(x0[..., 3:6] @ I, dim=-1)
    H1 = torch.linalg.vector_norm(x1[..., 3:6] @ I, dim=-1)
    torch.testing.assert_close(H1, H0, rtol=1e-9, atol=0.0)


def test_torque_free_rotation_fixes_the_angular_momentum_vector_in_ned(tumble):
    # C(e) I w is constant in the inertial frame; this also checks the quaternion kinematics
    # (a sign slip in de/dt turns the vector at ~2|w|). RK4 attitude error over 300 steps at
    # |w| dt <= 0.02 is ~300*(0.02)^5/120 = 8e-9 rad; allow 1e-6.
    x0, x1 = tumble
    I = inertia(PARAMS)
    H0, H1 = momentum_ned(x0, I), momentum_ned(x1, I)
    err = torch.linalg.vector_norm(H1 - H0, dim=-1) / torch.linalg.vector_norm(H0, dim=-1)
    assert torch.all(err < 1e-6), err
    assert torch.all(torch.linalg.vector_norm(x1[..., 3:6] - x0[..., 3:6], dim=-1) > 1e-2)


def test_axisymmetric_body_precesses_at_the_closed_form_rate():
    # Ixx = Iyy = I1, Ixz = 0, Izz = I3: rdot = (Ixx - Iyy) p q / Izz = 0 and
    #   pdot = (Iyy - Izz)/Ixx q r = -lam q,   qdot = (Izz - Ixx)/Iyy p r = lam p,
    # with lam = (I3 - I1)/I1 * r, so (p, q) rotates at lam:
    #   p(t) = p0 cos(lam t) - q0 sin(lam t),  q(t) = p0 sin(lam t) + q0 cos(lam t).
    # I1 = 1e5, I3 = 189336.4, r = 1.5 rad/s: lam = 0.893364*1.5 = 1.340 rad/s, 4.0 rad in 3 s.
    I1, I3 = 100_000.0, PARAMS.Izz.item()
    params = PARAMS.replace(Ixx=I1, Iyy=I1, Ixz=0.0)
    p0, q0, r0 = 0.4, -0.25, 1.5
    x0 = tumbling_states()[:1].clone()
    x0[:, 3:6] = torch.tensor([p0, q0, r0], dtype=torch.float64)
    x1 = integrate(x0, params)

    lam = (I3 - I1) / I1 * r0
    t = STEPS * DT
    assert lam * t == pytest.approx(4.02, abs=0.01)
    c, s = math.cos(lam * t), math.sin(lam * t)
    expected = torch.tensor([p0 * c - q0 * s, p0 * s + q0 * c, r0], dtype=torch.float64)
    # RK4 phase error ~ 300*(lam dt)^5/120 = 1e-9 rad on |(p, q)| = 0.47 rad/s.
    torch.testing.assert_close(x1[0, 3:6], expected, rtol=0.0, atol=1e-8)


def test_without_air_the_cg_accelerates_at_g_down_in_ned():
    # d/dt (C v_b) = C (v_b_dot + w x v_b) = (0, 0, g) whatever the attitude and rates.
    x = tumbling_states()
    dx = state_derivative(x, no_thrust(3), PARAMS, rho=0.0)
    accel_body = dx[..., 0:3] + torch.linalg.cross(x[..., 3:6], x[..., 0:3])
    accel_ned = (quat_.to_dcm(x[..., 6:10]) @ accel_body.unsqueeze(-1)).squeeze(-1)
    g = PARAMS.g.item()
    expected = torch.tensor([0.0, 0.0, g], dtype=torch.float64).expand(3, 3)
    torch.testing.assert_close(accel_ned, expected, rtol=0.0, atol=1e-12)


def test_without_air_the_trajectory_is_a_free_fall_parabola(tumble):
    # north(t) = n0 + vN0 t, east(t) = e0 + vE0 t, h(t) = h0 - vD0 t - g t^2/2 (h is up).
    # With t = 3 s: g t^2/2 = 32.174*4.5 = 144.78 ft. The body-axis velocity is integrated in a
    # rotating frame, so RK4 is not exact here; its error over 3 s is ~1e-5 ft.
    x0, x1 = tumble
    t = STEPS * DT
    g = PARAMS.g.item()
    v_ned0 = (quat_.to_dcm(x0[..., 6:10]) @ x0[..., 0:3].unsqueeze(-1)).squeeze(-1)
    v_ned1 = (quat_.to_dcm(x1[..., 6:10]) @ x1[..., 0:3].unsqueeze(-1)).squeeze(-1)
    torch.testing.assert_close(
        v_ned1, v_ned0 + torch.tensor([0.0, 0.0, g * t]), rtol=0.0, atol=1e-4
    )
    torch.testing.assert_close(x1[..., 10], x0[..., 10] + v_ned0[..., 0] * t, rtol=0.0, atol=1e-3)
    torch.testing.assert_close(x1[..., 11], x0[..., 11] + v_ned0[..., 1] * t, rtol=0.0, atol=1e-3)
    torch.testing.assert_close(
        x1[..., 12], x0[..., 12] - v_ned0[..., 2] * t - 0.5 * g * t**2, rtol=0.0, atol=1e-3
    )
