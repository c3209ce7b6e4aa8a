"""``simulate`` of one aircraft flies the single-aircraft fast path; its record (samples, load
factor, thrust, the alive mask, the end reason and the env's own recovery figures) is the one
``env.step`` gives, through a ground impact and through the seed spin's first seconds with
the throttle (``tests/envs/test_single_aircraft.py`` holds every entry of the step to 1e-6 over
60 s; this checks what ``simulate`` does with them)."""

from __future__ import annotations

import pytest
import torch

from harv_torchrl.controllers import make_controller
from harv_torchrl.controllers.throttle import ThrottleProcedure
from harv_torchrl.dynamics import DEG
from harv_torchrl.envs import HarvSpinEnv, UpsetDistribution
from harv_torchrl.evaluation.scenarios import seed_env
from harv_torchrl.evaluation.simulate import simulate, single_aircraft

#: 60 ft above the ground at 400 ft/s, diving 30 deg: the ground ends it within a second.
DIVE = dict(V=400.0, alpha=5 * DEG, beta=0.0, p=0.0, q=0.0, r=0.0, mu=0.0, gamma=-30 * DEG, h=60.0)


def _both(make_env, controller, seconds: float):
    fast = simulate(make_env(), controller, seconds=seconds)
    eager = simulate(make_env(), controller, seconds=seconds, fast=False)
    return fast, eager


def _same_record(fast, eager) -> None:
    torch.testing.assert_close(fast.t, eager.t)
    assert torch.equal(fast.alive, eager.alive)
    assert torch.equal(fast.end_reason, eager.end_reason)
    for name in ("outputs", "surfaces", "load_factor", "thrust", "initial", "target"):
        a, b = getattr(fast, name), getattr(eager, name)
        assert a.shape == b.shape and a.dtype == b.dtype, name
        # float32 records of float64 (fast) and float32 (eager) physics
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-4, msg=name)
    for name in ("env_time_to_recover", "env_altitude_lost"):
        torch.testing.assert_close(getattr(fast, name), getattr(eager, name), rtol=1e-5, atol=0.01)


def test_a_ground_impact_is_recorded_as_the_env_records_it():
    def make_env():
        upsets = UpsetDistribution(**{k: (v, v) for k, v in DIVE.items()})
        return HarvSpinEnv(
            num_envs=1, reset_mode="upset", upsets=upsets, control_period=0.1, seed=4
        )

    assert single_aircraft(make_env())
    fast, eager = _both(make_env, make_controller("neutral"), 3.0)
    _same_record(fast, eager)
    assert int(fast.end_reason[0]) != 0 and not bool(fast.alive[0, -1])  # it hit the ground


def test_the_seed_spin_with_the_throttle_is_recorded_as_the_env_records_it():
    ctrl = ThrottleProcedure(make_controller("pare"))
    fast, eager = _both(lambda: seed_env(seconds=4.0, throttle=True), ctrl, 4.0)
    _same_record(fast, eager)
    assert bool(fast.alive.all())
    assert float(fast.load_factor.abs().max()) > 0.1 and float(fast.thrust.min()) > 0


def test_fast_true_on_a_batch_names_what_it_needs():
    env = HarvSpinEnv(num_envs=2, reset_mode="upset", control_period=0.1)
    assert not single_aircraft(env)
    with pytest.raises(ValueError, match="num_envs=2"):
        simulate(env, make_controller("neutral"), seconds=0.2, fast=True)
