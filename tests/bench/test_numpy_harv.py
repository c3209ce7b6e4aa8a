"""The NumPy single-aircraft baseline is an independent implementation of the same plant: its
derivative, RK4 step and outputs match the torch plant in float64 on random states, and its
Gymnasium env passes Gymnasium's checker and flies the same spin as the torch env."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from harv_torchrl.bench.numpy_harv import NumpyHarv, NumpyHarvGymEnv, density
from harv_torchrl.dynamics import default_params, wind_to_body
from harv_torchrl.dynamics import density as torch_density
from harv_torchrl.dynamics.equations import state_derivative
from harv_torchrl.dynamics.frames import flight_outputs
from harv_torchrl.dynamics.integrators import plant_step


@pytest.fixture(scope="module")
def random_states():
    g = torch.Generator().manual_seed(7)
    # wind-axis boxes across the whole data range, every attitude, 1,000-40,000 ft
    lo = torch.tensor([100, -0.2, -0.3, -2, -1, -2, -3.1, -1.5, -3.1, 1_000.0], dtype=torch.float64)
    hi = torch.tensor([900, 1.5, 0.3, 2, 1, 2, 3.1, 1.5, 3.1, 40_000.0], dtype=torch.float64)
    x = wind_to_body(lo + (hi - lo) * torch.rand(48, 10, generator=g, dtype=torch.float64))
    u = torch.rand(48, 4, generator=g, dtype=torch.float64) * torch.tensor(
        [0.6, 0.8, 1.0, 20_000.0]
    ) - torch.tensor([0.43, 0.4, 0.5, 0.0])
    return x, u


def test_derivative_step_and_outputs_match_the_torch_plant_to_1e9(random_states):
    x, u = random_states
    p = default_params()
    d_ref, s_ref = state_derivative(x, u, p), plant_step(x, u, p, 0.01)
    y_ref = flight_outputs(s_ref)
    plant = NumpyHarv()
    for i in range(x.shape[0]):
        xi, ui = x[i].numpy(), u[i].numpy()
        d = plant.derivative(xi, ui)
        scale = np.maximum(np.abs(d_ref[i].numpy()), 1.0)
        assert np.abs(d - d_ref[i].numpy()).max() / scale.max() < 1e-9
        s = plant.step(xi, ui, 0.01)
        assert np.abs(s - s_ref[i].numpy()).max() < 1e-9 * max(1.0, np.abs(s).max())
        assert np.abs(plant.outputs(s) - y_ref[i].numpy()).max() < 1e-9 * 4e4


@pytest.mark.parametrize("h", [0.0, 15_000.0, 36_089.0, 45_000.0, 70_000.0])
def test_density_matches_across_atmosphere_layers(h):
    ref = float(torch_density(torch.tensor(h, dtype=torch.float64)))
    assert density(h) == pytest.approx(ref, rel=1e-12)


def test_gym_env_passes_the_checker_and_flies_the_torch_envs_spin():
    from gymnasium.utils.env_checker import check_env

    from harv_torchrl.envs import HarvSpinEnv

    torch_env = HarvSpinEnv(
        num_envs=1,
        reset_mode="spin",
        bank_size=1,
        bank_noise=0.0,
        handover_noise=0.0,
        dtype=torch.float64,
        seed=0,
        control_period=0.1,
        stagger_start=False,
        target_alpha=0.3,
    )
    td = torch_env.reset()
    env = NumpyHarvGymEnv(td["plant_state"].numpy())
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert np.allclose(obs, td["observation"][0].numpy(), atol=1e-5)
    a = np.array([0.1, -0.2, 0.3])
    for _ in range(20):  # 2 s of the same command in both
        obs, reward, terminated, truncated, _ = env.step(a)
        td["action"] = torch.tensor([a], dtype=torch.float64)
        td = torch_env.step(td)["next"]
    assert not terminated and not truncated and np.isfinite(reward)
    assert np.allclose(obs, td["observation"][0].numpy(), atol=1e-5)
