"""The SMC's model: the autograd control-effectiveness matrix equals finite differences of the
plant, and the damped pseudo-inverse stays bounded where effectiveness vanishes."""

from __future__ import annotations

import pytest
import torch

from harv_torchrl.controllers import SlidingModeController
from harv_torchrl.controllers._plant import plant_params, rate_dynamics
from harv_torchrl.dynamics import default_params, state_derivative
from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.envs.initial_conditions import spin_bank

DEG = torch.pi / 180


def _handover():
    x = spin_bank(1, noise=(0.0,) * 8, dtype=torch.float64)
    return x, torch.tensor([[-25 * DEG, 0.0, 0.0]], dtype=torch.float64)


def _perturbed_upsets():
    """Five upsets, each with its own airframe (derivatives, mass, inertia +/-20 %)."""
    env = HarvSpinEnv(
        num_envs=5,
        reset_mode="upset",
        seed=3,
        dtype=torch.float64,
        param_spread={"coef": 0.2, "mass": 0.2, "inertia": 0.2},
    )
    td = env.reset()
    return td["plant_state"], td["surfaces"], td["params", "thrust"].unsqueeze(-1), plant_params(td)


@pytest.mark.parametrize("case", ["seed handover", "perturbed upsets"])
def test_effectiveness_matrix_matches_central_differences(case):
    """Per aircraft: the Jacobian is taken on the batch stacked once per surface, so a row
    mixed up with another aircraft (or another aircraft's airframe) would show here."""
    if case == "seed handover":
        x, u = _handover()
        T, params = torch.tensor([[1000.0]], dtype=torch.float64), default_params()
    else:
        x, u, T, params = _perturbed_upsets()
        assert params.mass.shape == (5,) and params.mass.unique().numel() == 5
    f, G, xdot = rate_dynamics(x, u, T, params)
    assert G.shape == (x.shape[0], 3, 3)
    h = 1e-6
    for j in range(3):
        e = torch.zeros_like(u)
        e[:, j] = h
        fd = (
            state_derivative(x, torch.cat((u + e, T), -1), params)[:, 3:6]
            - state_derivative(x, torch.cat((u - e, T), -1), params)[:, 3:6]
        ) / (2 * h)
        torch.testing.assert_close(G[:, :, j], fd, rtol=1e-6, atol=1e-9)
    full = state_derivative(x, torch.cat((u, T), -1), params)
    torch.testing.assert_close(f, full[:, 3:6])
    torch.testing.assert_close(xdot, full)


def test_rudder_opposes_the_left_spin_in_this_sign_convention():
    """d(r_dot)/d(dr) < 0 at the handover: rudder of the same sign as r (< 0) raises r_dot."""
    x, u = _handover()
    _, G, _ = rate_dynamics(x, u, torch.tensor([[1000.0]], dtype=torch.float64), default_params())
    assert float(x[0, 5]) < 0 and float(G[0, 2, 2]) < 0


def test_batched_action_equals_per_aircraft_actions():
    env = HarvSpinEnv(
        num_envs=4,
        reset_mode="upset",
        target_alpha=0.3,
        seed=1,
        param_spread={"coef": 0.2, "mass": 0.2, "inertia": 0.2},
    )
    td = env.reset()
    smc = SlidingModeController()
    batched = smc(td.clone())["action"]
    single = torch.cat([smc(td[i : i + 1].clone())["action"] for i in range(4)])
    torch.testing.assert_close(batched, single, rtol=1e-4, atol=1e-5)


def test_zero_effectiveness_gives_a_bounded_command():
    """With every aerodynamic coefficient scaled to zero the surfaces have no effect (G = 0): the
    damped pseudo-inverse returns the current surfaces, not inf or NaN."""
    env = HarvSpinEnv(num_envs=2, reset_mode="upset", target_alpha=0.3, seed=2)
    td = env.reset()
    nominal = SlidingModeController()(td.clone())["action"]
    td["params", "coef_scale"] = torch.zeros_like(td["params", "coef_scale"])
    out = SlidingModeController(model="aircraft")(td.clone())["action"]
    torch.testing.assert_close(out, td["surfaces"])
    # the default design model is the nominal airframe: the true aircraft's params are unknown
    torch.testing.assert_close(SlidingModeController()(td.clone())["action"], nominal)


@pytest.mark.parametrize(
    "bad", [{"phi": 0.0}, {"k_alpha": -1.0}, {"damping": -1.0}, {"model": "true"}]
)
def test_invalid_gains_are_rejected(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        SlidingModeController(**bad)
