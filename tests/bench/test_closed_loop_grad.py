"""The closed-loop fine-tuning bench (``harv_torchrl.bench.closed_loop_grad``) on a shipped
policy: its gradient and no-gradient flights are one flight, and the recovery knots it takes
from the env's latch are where the optimiser's objective finds the condition met."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from harv_torchrl.bench.closed_loop_grad import measure

POLICY = Path(__file__).resolve().parents[2] / "docs" / "policies" / "smooth" / "seed0"


def test_the_bench_differentiates_the_flight_it_then_re_flies():
    # departures (they recover within seconds) from the suite's small banks
    small = {"bank_size": 2, "departure_bank_size": 16, "reset_mode": "departure"}
    out = measure(str(POLICY), n=8, seconds=10.0, window=5, eps=(0.0, 1e-3), env_overrides=small)
    assert 1 <= out["used"] <= 8 and out["aircraft"] == 8
    assert math.isfinite(out["grad_norm"]) and out["grad_norm"] > 0
    assert out["param_norm"] > 0
    still, moved = out["rows"]
    # step 0: the no-gradient flight is the differentiated one, and every aircraft meets the
    # recovered condition (margin 1) at the knot the env's latch gave it
    assert still["objective"] == pytest.approx(out["objective"], rel=1e-9)
    assert still["met"] == 1.0
    # and the whole flight again recovers every one, with the same altitude lost
    assert still["recovered"] == 1.0 and still["latch_ratio_p50"] == pytest.approx(1.0)
    # a step moves the weights: the flight changes
    assert moved["objective"] != still["objective"]


def test_the_soft_first_passage_counts_the_altitude_lost_before_the_last_exit():
    """A synthetic history, 10 ft a sample: rolling at 1 rad/s (out of the condition) at
    samples 0-3 and again at 6, calm at the target elsewhere. Up to the last exit (sample 6)
    every step counts as out of the condition; after it, by sigmoid(-1 / tau) each; none
    from ``upto`` on."""
    import torch

    from harv_torchrl.bench.closed_loop_grad import soft_first_passage
    from harv_torchrl.dynamics.state import OUTPUTS

    T = 12
    y = torch.zeros(1, T, len(OUTPUTS), dtype=torch.float64)
    y[0, :, OUTPUTS.index("V")] = 400.0
    y[0, :, OUTPUTS.index("h")] = 10_000.0 - 10.0 * torch.arange(T, dtype=torch.float64)
    y[0, [0, 1, 2, 3, 6], OUTPUTS.index("p")] = 1.0
    target = torch.zeros(1, 3, dtype=torch.float64)
    calm = torch.sigmoid(torch.tensor(-1.0 / 0.2, dtype=torch.float64)).item()
    full = soft_first_passage(y, target, torch.tensor([T]))
    # the steps from samples 0 .. 6 weigh `out` (the last exit is sample 6), those from 7 .. 10
    # weigh `calm`
    out = torch.sigmoid(torch.tensor((1.0 / 0.17 - 1.0) / 0.2, dtype=torch.float64)).item()
    assert full.item() == pytest.approx((7 * out + 4 * calm) * 0.01, rel=1e-9)
    cut = soft_first_passage(y, target, torch.tensor([4]))
    assert cut.item() == pytest.approx(4 * out * 0.01, rel=1e-9)
