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
    # a step moves the weights: the flight changes
    assert moved["objective"] != still["objective"]
