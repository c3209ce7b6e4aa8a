"""PARE recovers from the paper's seed spin; neutral controls do not in the same time.

Scenario and criteria as in ``test_smc_seed_spin.py`` (recovered condition reached and held 2 s
within 40 s of handover, no ground or envelope exit). Measured (this plant, float32): PARE
recovered 17.0 s after handover, 4,022 ft lost; neutral controls still spin 20 s after handover
(and arrest the rotation only ~35 s after it, just above the ground).
"""

from __future__ import annotations

import torch

from harv_torchrl.controllers import make_controller
from harv_torchrl.evaluation import seed_env, simulate

from .test_smc_seed_spin import assert_recovers


def test_pare_recovers_from_the_seed_spin():
    assert_recovers("pare")


def test_neutral_controls_still_spin_when_pare_has_recovered():
    rec = simulate(seed_env(seconds=20.0), make_controller("neutral"))
    m = rec.metrics()
    assert not bool(m["recovered"][0]) and torch.isnan(m["time_to_recover_s"][0])
    assert float(rec.outputs[0, -1, 3:6].norm()) > 0.5  # still rotating at 20 s
