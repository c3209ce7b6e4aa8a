"""The imitation bench (``harv_torchrl.bench.imitation``): the fit learns and is deterministic
per seed, a controller flies at its own control period, and a bound-like record of real SMC
flights goes through pairs, fit and flight with the ratio to the record's own altitude."""

from __future__ import annotations

import pytest
import torch

from harv_torchrl.bench.imitation import Cloned, fit, fly, pairs
from harv_torchrl.controllers import make_controller
from harv_torchrl.dynamics.actuators import surface_bounds
from harv_torchrl.evaluation.metrics import trajectory_metrics
from harv_torchrl.evaluation.open_loop import knot_commands
from harv_torchrl.evaluation.scenarios import scenario_states, states_env
from harv_torchrl.evaluation.simulate import simulate


def test_fit_learns_a_smooth_map_and_repeats_for_a_seed():
    low, high = surface_bounds(dtype=torch.float32)
    gen = torch.Generator().manual_seed(1)
    obs = torch.randn(2048, 11, generator=gen)
    w = torch.randn(11, 3, generator=gen) * 0.3
    act = (high + low) / 2 + (high - low) / 2 * torch.tanh(obs @ w)
    policy, loss = fit(obs, act, low, high, epochs=20, seed=3)
    before = (((act - (high + low) / 2) / ((high - low) / 2)) ** 2).mean()
    assert loss < 0.05 * float(before)
    again, loss2 = fit(obs, act, low, high, epochs=20, seed=3)
    assert loss2 == loss and torch.equal(policy(obs[:8]), again(obs[:8]))
    other, loss3 = fit(obs, act, low, high, epochs=20, seed=4)
    assert not torch.equal(policy(obs[:8]), other(obs[:8]))


class _Probe:
    """The SMC at a 0.1-s period, recording when it is asked."""

    control_period = 0.1

    def __init__(self):
        self.smc, self.times = make_controller("smc"), []

    def __call__(self, td):
        self.times.append(float(td["time"][0]))
        return self.smc(td)


def test_a_controller_flies_at_its_own_control_period():
    x, u = scenario_states("departures", 2, seed=0)
    probe = _Probe()
    fly(probe, x, u, torch.full((2,), float("nan")), seconds=2.0)
    steps = torch.tensor(probe.times).diff()
    assert len(probe.times) == 20 and torch.allclose(steps, torch.full_like(steps, 0.1))
    assert Cloned.control_period == 0.1  # the demonstrations' knot period


def _smc_record(n: int = 3, seconds: float = 12.0) -> dict:
    """A record shaped like a bound's: the SMC's own flights of ``n`` departures (the first
    does not recover within 12 s)."""
    x, u = scenario_states("departures", n, seed=0)
    env = states_env(x.float(), u.float(), seconds=seconds)
    rec = simulate(env, make_controller("smc"))
    m = trajectory_metrics(rec.t, rec.outputs, rec.surfaces, rec.target, alive=rec.alive)
    return {
        "states": x,
        "initial_surfaces": u,
        "commands": knot_commands(rec, 0.1, round(seconds / 0.1)).double(),
        "recovered": m["recovered"],
        "time_to_recover_s": m["time_to_recover_s"],
        "altitude_lost_ft": m["altitude_lost_ft"],
    }


@pytest.mark.slow  # six flights of 12-22 s: about a minute on a busy 2-core machine
def test_pairs_keep_the_first_recovered_aircraft_and_a_fit_of_them_flies():
    record = _smc_record()
    first = record["recovered"].nonzero().flatten()[:2]  # only recoveries are demonstrations
    assert first.numel() == 2 and not record["recovered"].all()
    obs, act, x, u, b = pairs([record], limit=2)
    assert x.shape == (2, 13) and torch.equal(x, record["states"][first])
    assert torch.equal(b, record["altitude_lost_ft"][first])
    assert obs.shape[0] == act.shape[0] > 20 and obs.shape[1] == 11
    one = pairs([record], limit=1)
    assert 0 < one[0].shape[0] < obs.shape[0] and torch.equal(one[2], record["states"][first[:1]])
    three = pairs([record, record], limit=3)  # the limit carries over to the next bank
    assert torch.equal(three[2], record["states"][torch.cat((first, first[:1]))])
    # the SMC flown again against its own flights: every ratio is 1; a NaN bound is left out
    smc = fly(make_controller("smc"), x, u, b, seconds=12.0)
    assert smc["recovered"] == 1.0 and smc["ratio_p50"] == pytest.approx(1.0, abs=1e-6)
    half = fly(make_controller("smc"), x, u, torch.stack((b[0] / 2, b[1] * 0 + 1e9)), seconds=12.0)
    assert half["ratio_p50"] == pytest.approx((2.0 + float(b[1]) / 1e9) / 2, rel=1e-6)
    nan = fly(
        make_controller("smc"), x, u, torch.stack((b[0] / 2, b[1] * float("nan"))), seconds=12.0
    )
    assert nan["ratio_p50"] == pytest.approx(2.0, rel=1e-6)
    low, high = surface_bounds(dtype=torch.float32)
    policy, _ = fit(obs, act, low, high, epochs=30)
    row = fly(Cloned(policy), x, u, b, seconds=12.0)
    assert row["aircraft"] == 2 and row["tv_p50_rad"] > 0.0
