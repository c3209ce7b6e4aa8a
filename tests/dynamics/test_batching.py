"""Batching and precision contracts: the plant is a function of each aircraft's own row.

Tolerances: float64 results may differ between batch layouts in the last bit, because ATen's CPU
kernels run SIMD (Sleef) transcendental functions on full vectors and the scalar libm versions on
a loop's tail, which can round differently; 1e-12 relative is a thousand ulps of headroom and still
far below any physical effect.
"""

from __future__ import annotations

import torch

from harv_torchrl.dynamics import (
    body_to_wind,
    default_params,
    flight_outputs,
    plant_step,
    state_derivative,
    wind_to_body,
)

from ._states import random_wind_states

PARAMS = default_params()


def random_batch(n: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    xw, u = random_wind_states(n, seed, max_beta_deg=40.0)
    return wind_to_body(xw), u


def test_batched_derivative_equals_looped():
    x, u = random_batch(7)
    batched = state_derivative(x, u, PARAMS)
    looped = torch.stack([state_derivative(x[i], u[i], PARAMS) for i in range(7)])
    assert looped.shape == (7, 13)
    torch.testing.assert_close(batched, looped, rtol=1e-12, atol=1e-12)


def test_batched_plant_step_equals_looped():
    x, u = random_batch(7, seed=1)
    batched = plant_step(x, u, PARAMS, 0.01)
    looped = torch.stack([plant_step(x[i], u[i], PARAMS, 0.01) for i in range(7)])
    torch.testing.assert_close(batched, looped, rtol=1e-12, atol=1e-12)


def test_cpu_results_do_not_depend_on_batch_size():
    x, u = random_batch(1, seed=2)
    ref = state_derivative(x, u, PARAMS)[0]
    for n in (16, 1024):
        # Row 0 of a batch whose other rows differ (not copies: a broadcast bug would show).
        xb, ub = random_batch(n, seed=3)
        xb[0], ub[0] = x[0], u[0]
        torch.testing.assert_close(
            state_derivative(xb, ub, PARAMS)[0], ref, rtol=1e-12, atol=1e-12, msg=f"batch {n}"
        )
        torch.testing.assert_close(
            plant_step(xb, ub, PARAMS, 0.01)[0],
            plant_step(x, u, PARAMS, 0.01)[0],
            rtol=1e-12,
            atol=1e-12,
        )


def test_float32_agrees_with_float64():
    # Inputs rounded to float32 carry 6e-8 relative error; the derivative is a sum of terms no
    # larger than each component's batch-wide magnitude, so the float32 result should be within a
    # few hundred float32 ulps of that magnitude. Bound: 1e-5 of the component's largest value
    # over the batch (observed ~4e-7), tight enough to catch a constant stuck at float32 against
    # float64 intermediates or a silently dropped term.
    x, u = random_batch(256, seed=4)
    d64 = state_derivative(x, u, PARAMS)
    d32 = state_derivative(x.float(), u.float(), PARAMS.to(dtype=torch.float32))
    assert d32.dtype == torch.float32
    scale = d64.abs().amax(dim=0)
    err = (d32.double() - d64).abs().amax(dim=0) / scale
    assert torch.all(err < 1e-5), err


def test_extra_leading_dimensions_are_batch_dimensions():
    x, u = random_batch(6, seed=5)
    x23, u23 = x.reshape(2, 3, 13), u.reshape(2, 3, 4)
    d = state_derivative(x23, u23, PARAMS)
    assert d.shape == (2, 3, 13)
    torch.testing.assert_close(
        d.reshape(6, 13), state_derivative(x, u, PARAMS), rtol=1e-12, atol=1e-12
    )
    step = plant_step(x23, u23, PARAMS, 0.01)
    assert step.shape == (2, 3, 13)
    torch.testing.assert_close(
        step.reshape(6, 13), plant_step(x, u, PARAMS, 0.01), rtol=1e-12, atol=1e-12
    )
    assert body_to_wind(x23).shape == (2, 3, 10)
    assert flight_outputs(x23).shape == (2, 3, 13)
    torch.testing.assert_close(wind_to_body(body_to_wind(x23)), x23, rtol=1e-12, atol=1e-12)


def test_per_aircraft_parameters_broadcast_over_the_batch():
    # HarvParams fields may carry one value per aircraft: a batch with masses (m1, m2, m3) and
    # roll inertias equals three runs with scalar parameters.
    x, u = random_batch(3, seed=7)
    masses = torch.tensor([900.0, 1111.74, 1400.0], dtype=torch.float64)
    ixx = torch.tensor([20_000.0, 22_632.6, 30_000.0], dtype=torch.float64)
    batched = state_derivative(x, u, PARAMS.replace(mass=masses, Ixx=ixx))
    for i in range(3):
        single = state_derivative(
            x[i], u[i], PARAMS.replace(mass=masses[i].item(), Ixx=ixx[i].item())
        )
        torch.testing.assert_close(batched[i], single, rtol=1e-12, atol=1e-12)
    assert not torch.allclose(batched[0, :3], batched[2, :3])
