"""Actuator contracts: the paper's position limits (section IV: stabilator [-25, 10] deg,
aileron +/-25 deg, rudder +/-30 deg) and an ideal rate-limited servo at the HARV's surface rates
(stabilator 40, aileron 100, rudder 82 deg/s)."""

from __future__ import annotations

import math

import torch

from harv_torchrl.dynamics import DEG, rate_bounds, rate_limited, saturate, surface_bounds

LO, HI = surface_bounds()
RATE = rate_bounds()
DT = 0.01


def deg(*values: float) -> torch.Tensor:
    return torch.tensor(values, dtype=torch.float64) * DEG


def test_surface_bounds_are_the_papers_limits():
    torch.testing.assert_close(LO, deg(-25.0, -25.0, -30.0), rtol=1e-15, atol=0.0)
    torch.testing.assert_close(HI, deg(10.0, 25.0, 30.0), rtol=1e-15, atol=0.0)


def test_rate_bounds_are_the_harv_surface_rates():
    torch.testing.assert_close(RATE, deg(40.0, 100.0, 82.0), rtol=1e-15, atol=0.0)


def test_saturation_clamps_each_surface_to_its_own_limits():
    cmd = torch.stack((deg(-90.0, 90.0, -90.0), deg(90.0, -90.0, 90.0)))
    torch.testing.assert_close(
        saturate(cmd, LO, HI),
        torch.stack((deg(-25.0, 25.0, -30.0), deg(10.0, -25.0, 30.0))),
        rtol=0.0,
        atol=0.0,
    )


def test_saturation_passes_commands_inside_the_limits_unchanged():
    cmd = torch.stack((deg(-24.9, 24.9, -29.9), deg(9.9, -24.9, 29.9), deg(0.0, 0.0, 0.0)))
    torch.testing.assert_close(saturate(cmd, LO, HI), cmd, rtol=0.0, atol=0.0)


def test_saturation_keeps_the_batch_shape():
    cmd = torch.zeros(2, 5, 3, dtype=torch.float64)
    assert saturate(cmd, LO, HI).shape == (2, 5, 3)


def test_rate_limit_moves_at_most_rate_times_dt_per_step():
    # From neutral toward (+60, -60, +6.5) deg: per step the stabilator may move
    # 40*0.01 = 0.4 deg, the aileron 1.0 deg, the rudder 0.82 deg.
    pos = torch.zeros(3, dtype=torch.float64)
    cmd = deg(60.0, -60.0, 6.5)
    for _ in range(40):
        nxt = rate_limited(pos, cmd, RATE, DT, LO, HI)
        assert torch.all((nxt - pos).abs() <= RATE * DT * (1 + 1e-12))
        pos = nxt
    # Targets are the saturated command: (10, -25, 6.5) deg.
    # Steps needed: 10/0.4 = 25, 25/1.0 = 25, 6.5/0.82 = 7.9 -> 8; all there after 40 steps.
    torch.testing.assert_close(pos, deg(10.0, -25.0, 6.5), rtol=0.0, atol=1e-15)


def test_rate_limit_reaches_a_target_in_the_expected_number_of_steps():
    pos = torch.zeros(3, dtype=torch.float64)
    cmd = deg(-20.0, 20.0, -20.0)
    # -20 deg at 0.4 deg/step: 50 steps; 20 deg at 1.0: 20 steps; 20 deg at 0.82: ceil(24.4) = 25.
    needed = [math.ceil(20.0 / (r * DT / DEG) - 1e-9) for r in RATE.tolist()]
    assert needed == [50, 20, 25]
    arrived = [None, None, None]
    for k in range(1, 61):
        pos = rate_limited(pos, cmd, RATE, DT, LO, HI)
        for i in range(3):
            if arrived[i] is None and abs(pos[i].item() - cmd[i].item()) < 1e-15:
                arrived[i] = k
    assert arrived == needed
    torch.testing.assert_close(pos, cmd, rtol=0.0, atol=1e-15)


def test_rate_limited_servo_holds_still_at_its_command():
    pos = deg(-3.0, 7.0, 12.0)
    torch.testing.assert_close(rate_limited(pos, pos, RATE, DT, LO, HI), pos, rtol=0.0, atol=0.0)
