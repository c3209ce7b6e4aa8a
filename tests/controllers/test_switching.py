"""``pare_smc``: PARE's action above 1 rad/s of rotation, the SMC's below, per aircraft."""

from __future__ import annotations

import pytest
import torch

from harv_torchrl.controllers import make_controller
from harv_torchrl.dynamics.state import OBS
from harv_torchrl.envs import HarvSpinEnv


def test_each_aircraft_gets_the_law_of_its_rotation_rate():
    env = HarvSpinEnv(num_envs=64, reset_mode="upset", seed=0, target_alpha=0.3)
    td = env.reset()
    omega = td["observation"][:, [OBS["p"], OBS["q"], OBS["r"]]].norm(dim=-1)
    spinning = omega > 1.0
    assert 0 < int(spinning.sum()) < 64  # both laws are exercised
    with torch.no_grad():
        both = make_controller("pare_smc")(td.clone())["action"]
        pare = make_controller("pare")(td.clone())["action"]
        smc = make_controller("smc")(td.clone())["action"]
    torch.testing.assert_close(both[spinning], pare[spinning])
    torch.testing.assert_close(both[~spinning], smc[~spinning])
    assert not torch.allclose(pare, smc)


def test_a_bad_switch_rate_is_named():
    with pytest.raises(ValueError, match="omega_spin must be > 0 rad/s, got -1"):
        make_controller("pare_smc", omega_spin=-1)
