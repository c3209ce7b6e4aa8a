"""The integration-step bench (``harv_torchrl.bench.integration_step``): its error measure on
hand-computed values, and on a shipped policy's flights, the reference row against itself."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from harv_torchrl.bench.integration_step import measure, relative_errors

POLICY = Path(__file__).resolve().parents[2] / "docs" / "policies" / "smooth" / "seed0"


def test_relative_errors_count_only_the_aircraft_both_flights_recovered():
    rec0 = torch.tensor([True, True, False, True])
    rec = torch.tensor([True, False, True, True])
    lost0 = torch.tensor([1000.0, 500.0, 800.0, 400.0])
    lost = torch.tensor([1100.0, 9999.0, 100.0, 300.0])
    err = relative_errors(rec0, lost0, rec, lost)
    assert err.tolist() == pytest.approx([0.1, 0.25])
    assert relative_errors(rec0, lost0, ~rec0, lost).numel() == 0


def test_the_reference_step_has_no_error_and_a_coarse_one_is_measured_against_it():
    small = {"bank_size": 2, "departure_bank_size": 16, "reset_mode": "departure"}
    out = measure(str(POLICY), n=8, seconds=10.0, dts=(0.1, 0.02), env_overrides=small)
    ref, coarse = out["rows"]
    assert (ref["dt"], coarse["dt"]) == (0.02, 0.1)  # the smallest first, whatever the order
    assert ref["recovered"] >= 1
    assert ref["rel_error_p50"] == 0.0 and ref["time_shift_p50_s"] == 0.0
    assert coarse["rel_error_p50"] is not None and coarse["rel_error_p90"] >= 0.0


def test_a_bad_step_is_refused_before_any_flight():
    with pytest.raises(ValueError, match=r"dt values must be in \(0, 1\] s, got \[0.0\]"):
        measure(str(POLICY), dts=(0.0,))
