"""The best-known-recovery optimiser: its gradients, its guarantees, and that it improves a real
recovery on the real plant."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch

from harv_torchrl.analysis.optimal import (
    OptimalConfig,
    compress,
    from_commands,
    make_step,
    objective,
    optimise,
    rollout,
    surface_box,
    to_commands,
)
from harv_torchrl.dynamics import default_params, wind_to_body
from harv_torchrl.dynamics.actuators import surface_bounds
from harv_torchrl.envs.terms import RecoveryCriteria, recovery_errors

GENERALIST = Path(__file__).resolve().parents[2] / "docs" / "policies" / "generalist"
TARGET = torch.tensor([[0.3, 0.0, 0.0]], dtype=torch.float64)


def _state(V=300.0, alpha=0.5, beta=0.05, p=0.3, q=0.1, r=0.4, mu=0.2, gamma=-0.4, h=12_000.0):
    xw = torch.tensor([[V, alpha, beta, p, q, r, mu, gamma, 0.0, h]], dtype=torch.float64)
    return wind_to_body(xw)


def test_commands_stay_inside_the_surface_limits_for_any_parameters():
    lo, hi = surface_bounds()
    u = to_commands(torch.linspace(-50, 50, 301, dtype=torch.float64)[:, None].expand(-1, 3))
    assert (u >= lo).all() and (u <= hi).all()
    mid, _ = surface_box()
    assert torch.allclose(to_commands(torch.zeros(3, dtype=torch.float64)), mid)
    inside = lo + (hi - lo) * torch.tensor([0.1, 0.5, 0.9], dtype=torch.float64)
    assert torch.allclose(to_commands(from_commands(inside)), inside, atol=1e-12)


def test_compress_maps_the_recovery_knot_and_keeps_the_tail():
    cmds = torch.arange(30, dtype=torch.float64)[:, None].expand(-1, 3)
    out = compress(cmds, 20, 10, 16)
    assert out.shape == (16, 3)
    assert out[0, 0] == 0 and out[5, 0] == 10  # twice as fast before the recovery knot
    assert out[10, 0] == 20 and out[15, 0] == 25  # the tail from the old recovery knot on
    assert torch.equal(compress(cmds, 20, 20, 30), cmds)


def test_objective_gradient_matches_finite_differences_on_a_tiny_problem():
    # Three knots of 0.1 s, recovery at knot 1 held for 2 knots: the exact gradient of the whole
    # penalised objective through RK4, the outputs and the penalties against central differences.
    crit = dataclasses.replace(RecoveryCriteria(), hold_s=0.2)
    cfg = OptimalConfig(substeps=2)
    step = make_step(default_params(), cfg.period, cfg.substeps)
    x0 = _state()
    K = torch.tensor([1])
    z = (
        0.3 * torch.randn(1, 3, 3, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    ).requires_grad_(True)

    def f(z):
        y = rollout(x0, to_commands(z), step)
        return objective(y, TARGET, K, 2, 5.0, cfg, criteria=crit)[0].sum()

    err = recovery_errors(rollout(x0, to_commands(z), step), TARGET, crit)
    assert (err[0, 1:] > cfg.margin + 0.05).any()  # the penalty is active, not a flat zero
    assert torch.autograd.gradcheck(f, (z,), eps=1e-6, atol=1e-6, rtol=1e-4)


def test_objective_altitude_and_met_flag():
    cfg = OptimalConfig()
    y = torch.zeros(1, 5, 13, dtype=torch.float64)
    y[..., 0] = 300.0  # V
    y[..., 1] = 0.3  # alpha on target, rates, beta, mu zero: the condition everywhere
    y[..., 12] = torch.tensor([10_000.0, 9_900.0, 9_700.0, 9_600.0, 9_500.0])
    loss, lost, met = objective(y, TARGET, torch.tensor([2]), 2, 1.0, cfg)
    assert lost.item() == pytest.approx(300.0) and met.item()
    assert loss.item() == pytest.approx(0.3)  # no penalty when inside the margin
    y[0, 4, 3] = 0.5  # |omega| 0.5 rad/s at the end of the hold: not met, penalised
    loss2, _, met2 = objective(y, TARGET, torch.tensor([2]), 2, 1.0, cfg)
    assert not met2.item() and loss2.item() > loss.item()


def test_optimise_rejects_bad_shapes_and_knots():
    x0 = _state()
    with pytest.raises(ValueError, match="z0 must be"):
        optimise(x0, TARGET, torch.zeros(2, 30, 3, dtype=torch.float64), torch.tensor([5]))
    with pytest.raises(ValueError, match="recovery knots must be in"):
        optimise(
            x0,
            TARGET,
            torch.zeros(1, 30, 3, dtype=torch.float64),
            torch.tensor([25]),
            OptimalConfig(iterations=0),
        )
    with pytest.raises(ValueError, match="margin"):
        OptimalConfig(margin=1.5)


def test_optimiser_recovers_earlier_than_the_policy_it_starts_from():
    # A real recovery: the shipped generalist flies a mildly rotating, banked, descending
    # aircraft back to the condition in the evaluation env. Warm-started from its applied
    # surfaces, a few ratcheting iterations must meet the condition at an earlier knot, and the
    # re-flight in the same env (float32, 0.01 s RK4) must confirm less altitude lost.
    from harv_torchrl.controllers import make_controller
    from harv_torchrl.evaluation.optimal import OpenLoop, knot_commands
    from harv_torchrl.evaluation.scenarios import states_env
    from harv_torchrl.evaluation.simulate import simulate

    x0 = _state(V=280.0, alpha=0.4, beta=0.03, p=0.3, q=0.05, r=0.2, mu=0.3, gamma=-0.3, h=8_000.0)
    rec = simulate(
        states_env(x0.float(), seconds=5.0, control_period=0.1), make_controller(f"rl={GENERALIST}")
    )
    m = rec.metrics()
    assert bool(m["recovered"][0])
    cfg = OptimalConfig(iterations=10, ratchet_every=2)
    hold = round(RecoveryCriteria().hold_s / cfg.period)
    kc = round(float(m["time_to_recover_s"][0]) / cfg.period)
    guess = knot_commands(rec, cfg.period, kc + hold + 1)
    res = optimise(x0, TARGET, from_commands(guess), torch.tensor([kc]), cfg)
    assert bool(res.recovered[0]) and int(res.knot[0]) < kc
    assert torch.isfinite(res.loss).all()
    fly = simulate(
        states_env(x0.float(), seconds=5.0, control_period=cfg.period),
        OpenLoop(res.commands, cfg.period),
    ).metrics()
    assert bool(fly["recovered"][0])
    assert float(fly["altitude_lost_ft"][0]) < float(m["altitude_lost_ft"][0]) - 5.0
    assert float(fly["altitude_lost_ft"][0]) == pytest.approx(
        float(res.altitude_lost_ft[0]), abs=5.0
    )
