"""The throttle option (``throttle=True``): a 4th action from idle to military power, lapsed
with density, spooling at the engine's rate with rate-limited actuators, delayed with the
surfaces, observed as a 12th entry; the evaluation's throttle procedure for surface-only
controllers and the bottom-of-pull-out report."""

from __future__ import annotations

import math

import pytest
import torch

from harv_torchrl.controllers import make_controller
from harv_torchrl.controllers.throttle import ThrottleProcedure
from harv_torchrl.dynamics import IDLE_THRUST_LBF, MILITARY_THRUST_LBF, SPOOL_SECONDS
from harv_torchrl.dynamics.engine import throttle_thrust
from harv_torchrl.envs import HarvSpinEnv

from ._states import at_state


def _env(**kw):
    """Two aircraft at 300 ft/s, alpha 10 deg, level at 10,000 ft."""
    kw = {
        "num_envs": 2,
        "reset_mode": "upset",
        "upsets": at_state(),
        "dtype": torch.float64,
        "seed": 0,
        "control_period": 0.1,
    } | kw
    return HarvSpinEnv(**kw)


def test_off_by_default_the_paper_interface_is_unchanged():
    env = _env()
    assert env.action_spec.shape == (2, 3)
    assert env.observation_spec["observation"].shape == (2, 11)
    td = env.reset()
    assert (td["throttle"] == 0).all()


def test_spec_bounds_and_observation():
    env = _env(throttle=True)
    spec = env.action_spec
    assert spec.shape == (2, 4)
    assert float(spec.space.low[0, 3]) == 0.0 and float(spec.space.high[0, 3]) == 1.0
    td = env.reset()
    assert td["observation"].shape == (2, 12) and td["privileged"].shape == (2, 14)
    td["action"] = torch.tensor([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.3]], dtype=torch.float64)
    nxt = env.step(td)["next"]
    torch.testing.assert_close(
        nxt["throttle"].squeeze(-1), torch.tensor([1.0, 0.3], dtype=torch.float64)
    )
    torch.testing.assert_close(nxt["observation"][:, 11], nxt["throttle"].squeeze(-1))
    with pytest.raises(ValueError, match=r"shape \(2, 4\) \[de, da, dr, throttle\], got \(2, 3\)"):
        env.step(td.set("action", torch.zeros(2, 3, dtype=torch.float64)))


def test_thrust_lapses_with_density_as_documented():
    env = _env(throttle=True)
    idle = torch.tensor([[IDLE_THRUST_LBF]], dtype=torch.float64)
    h = torch.tensor([[0.0], [20_000.0]], dtype=torch.float64)
    full = throttle_thrust(h, idle, torch.ones(2, 1, dtype=torch.float64), env.max_thrust)
    full = full.squeeze(-1)
    # ISA density ratio at 20,000 ft: 0.5328 (standard atmosphere tables)
    assert math.isclose(float(full[0]), MILITARY_THRUST_LBF, rel_tol=1e-9)
    assert math.isclose(float(full[1]), MILITARY_THRUST_LBF * 0.5328**0.7, rel_tol=2e-3)
    half = throttle_thrust(h, idle, torch.full((2, 1), 0.5, dtype=torch.float64), env.max_thrust)
    half = half.squeeze(-1)
    torch.testing.assert_close(half, (full + IDLE_THRUST_LBF) / 2)


def test_full_power_accelerates_by_thrust_over_mass():
    """Same level state, throttle 1 vs 0 for one 0.1 s step: the speed difference is
    (T_mil - T_idle) cos(alpha) cos(beta) / m dt to first order."""
    env = _env(throttle=True)
    td = env.reset()
    td["action"] = torch.tensor([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]], dtype=torch.float64)
    nxt = env.step(td)["next"]
    dV = float(nxt["flight", "V"][0] - nxt["flight", "V"][1])
    alpha, h = float(td["flight", "alpha"][0]), float(td["flight", "h"][0])
    thrust = throttle_thrust(
        torch.tensor([[h]], dtype=torch.float64),
        torch.tensor([[IDLE_THRUST_LBF]], dtype=torch.float64),
        torch.ones(1, 1, dtype=torch.float64),
        env.max_thrust,
    )
    mass = float(td["params", "mass"][0])
    expected = float(thrust - IDLE_THRUST_LBF) * math.cos(alpha) / mass * 0.1
    assert math.isclose(dV, expected, rel_tol=0.02), (dV, expected)


def test_rate_limited_engine_spools_in_spool_seconds_and_delay_applies():
    env = _env(throttle=True, actuator="rate_limited")
    td = env.reset()
    td["action"] = torch.tensor([[0.0, 0.0, 0.0, 1.0]] * 2, dtype=torch.float64)
    levels = []
    for _ in range(round(SPOOL_SECONDS / 0.1) + 2):
        td = env.step(td)["next"].set("action", td["action"])
        levels.append(float(td["throttle"][0]))
    assert math.isclose(levels[0], 0.1 / SPOOL_SECONDS, rel_tol=1e-9)
    assert levels[-3] < 1.0 and levels[-2] == 1.0 == levels[-1]
    delayed = _env(throttle=True, action_delay=1)
    td = delayed.reset()
    td["action"] = torch.tensor([[0.0, 0.0, 0.0, 1.0]] * 2, dtype=torch.float64)
    first = delayed.step(td)["next"]
    assert float(first["throttle"][0]) == 0.0
    second = delayed.step(first.set("action", td["action"]))["next"]
    assert float(second["throttle"][0]) == 1.0


def test_throttle_procedure_is_idle_until_the_recovered_latch():
    env = _env(throttle=True)
    ctrl = ThrottleProcedure(make_controller("neutral"))
    td = env.reset()
    assert ctrl(td)["action"].shape == (2, 4)
    assert (td["action"][:, 3] == 0).all()
    td.set("recovered", torch.tensor([[True], [False]]))
    torch.testing.assert_close(
        ctrl(td)["action"][:, 3], torch.tensor([1.0, 0.0], dtype=torch.float64)
    )
