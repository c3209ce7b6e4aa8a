"""The compiled single-aircraft plant (:mod:`harv_torchrl.dynamics.single`) is the torch plant:
derivative, RK4 and Euler steps and outputs agree to 1e-12 in float64 on random states across
the whole table, with perturbed airframes; and its plain-Python fallback (no Numba) computes the
same numbers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from harv_torchrl.dynamics import default_params, flight_outputs, plant_step, wind_to_body
from harv_torchrl.dynamics import single as S
from harv_torchrl.dynamics.equations import state_derivative

from ._states import random_wind_states


@pytest.fixture(scope="module")
def cases():
    xw, u = random_wind_states(64, seed=5)
    g = torch.Generator().manual_seed(5)
    scale = 1.0 + 0.3 * (2 * torch.rand(64, 33, generator=g, dtype=torch.float64) - 1)
    mass = 1.0 + 0.2 * (2 * torch.rand(64, generator=g, dtype=torch.float64) - 1)
    return wind_to_body(xw), u, scale, mass


def _airframe(i, scale, mass):
    p = default_params()
    p_i = dataclasses.replace(p, coef_scale=scale[i], mass=p.mass * mass[i])
    k, table = S.constants(p_i)
    return p_i, k, table, scale[i].numpy()


@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_derivative_step_and_outputs_match_the_torch_plant_to_1e12(cases, method):
    x, u, scale, mass = cases
    out = np.empty(13)
    for i in range(x.shape[0]):
        p_i, k, table, sc = _airframe(i, scale, mass)
        xi, ui = x[i].numpy(), u[i].numpy()
        d_ref = state_derivative(x[i], u[i], p_i).numpy()
        S.derivative(xi, ui, k, table, sc, out)
        assert np.abs(out - d_ref).max() <= 1e-12 * max(np.abs(d_ref).max(), 1.0), i
        y_ref = plant_step(x[i], u[i], p_i, 0.01, method=method).numpy()
        y = S.step(xi, ui, k, table, sc, 0.01, method == "euler")
        assert np.abs(y - y_ref).max() <= 1e-12 * max(np.abs(y_ref).max(), 1.0), i
        S.outputs(y, out)
        o_ref = flight_outputs(torch.from_numpy(y)).numpy()
        assert np.abs(out - o_ref).max() <= 1e-12 * max(np.abs(o_ref).max(), 1.0), i


def test_the_plain_python_fallback_computes_the_same_numbers(cases):
    if not S.HAVE_NUMBA:
        pytest.skip("numba is not installed: the module already runs as plain Python")
    x, u, scale, mass = cases
    for i in range(4):
        _, k, table, sc = _airframe(i, scale, mass)
        xi, ui = x[i].numpy(), u[i].numpy()
        jit = S.step(xi, ui, k, table, sc, 0.01, False)
        py = S.step.py_func(xi, ui, k, table, sc, 0.01, False)  # calls the compiled derivative
        d_jit, d_py = np.empty(13), np.empty(13)
        S.derivative(xi, ui, k, table, sc, d_jit)
        S.derivative.py_func(xi, ui, k, table, sc, d_py)
        np.testing.assert_allclose(py, jit, rtol=1e-14, atol=1e-12)
        np.testing.assert_allclose(d_py, d_jit, rtol=1e-13, atol=1e-10)
    h = np.array([0.0, 15_000.0, 40_000.0, 70_000.0])
    from harv_torchrl.dynamics import density

    ref = density(torch.from_numpy(h)).numpy()
    np.testing.assert_allclose([S.density(v) for v in h], ref, rtol=1e-13)
    np.testing.assert_allclose([S.density.py_func(v) for v in h], ref, rtol=1e-13)
