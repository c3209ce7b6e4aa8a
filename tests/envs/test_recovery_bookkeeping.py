"""Recovery bookkeeping contracts: ``"recovered"`` latches once the recovered condition (rates
below 0.17 rad/s, alpha, beta, mu within 2, 2, 5 deg of their targets) has held for
``RecoveryCriteria.hold_s``; ``"time_to_recover"`` and ``"altitude_lost"`` then report the time
since handover and the altitude lost when that held condition began (-1 before).

The aircraft starts in level trim at 500 ft/s and 10,000 ft (alpha, stabilator and thrust from
``trim_level``) with alpha_d = the trim alpha, and holds the trim stabilator: it is in the
recovered condition from the handover on, so it recovers at time 0 having lost no altitude.
"""

from __future__ import annotations

import pytest
import torch
from torchrl.envs.utils import step_mdp

from harv_torchrl.analysis import trim_level
from harv_torchrl.envs import HarvSpinEnv, RecoveryCriteria

from ._states import at_state

HOLD_S = 1.0
PERIOD = 0.05


@pytest.fixture(scope="module")
def trim():
    return trim_level(500.0, 10_000.0)


def trimmed_env(trim) -> HarvSpinEnv:
    alpha = trim.state["alpha"]
    return HarvSpinEnv(
        num_envs=1,
        reset_mode="upset",
        target_alpha=alpha,
        upsets=at_state(V=500.0, alpha=alpha, h=10_000.0),
        thrust=trim.controls["thrust"],
        recovery=RecoveryCriteria(hold_s=HOLD_S),
        control_period=PERIOD,
        seed=0,
    )


def test_recovered_latches_after_hold_with_zero_time_and_altitude_lost(trim):
    env = trimmed_env(trim)
    td = env.reset()
    assert td["time_to_recover"].item() == -1.0 and td["altitude_lost"].item() == -1.0
    hold_trim = torch.tensor([[trim.controls["de"], 0.0, 0.0]])
    history = []
    for _ in range(round(HOLD_S / PERIOD) + 4):
        td["action"] = hold_trim
        td = env.step(td)
        nxt = td["next"]
        history.append((nxt["time"].item(), nxt["recovered"].item()))
        assert not nxt["done"].any()
        td = step_mdp(td)

    latched_at = min(t for t, rec in history if rec)
    # The condition holds from the handover sample (t = 0), so it has held hold_s at t = hold_s:
    # the latch comes exactly then, not a control period earlier or later.
    assert abs(latched_at - HOLD_S) < 1e-4
    assert all(rec for t, rec in history if t >= latched_at)
    assert nxt["time_to_recover"].item() == 0.0  # the condition held from the handover on
    assert abs(nxt["altitude_lost"].item()) < 1.0  # ft
    assert abs(nxt["altitude_loss"].item()) < 5.0  # trimmed: altitude barely changes


def test_recovered_stays_latched_when_the_condition_is_lost(trim):
    env = trimmed_env(trim)
    td = env.reset()
    hold_trim = torch.tensor([[trim.controls["de"], 0.0, 0.0]])
    full_rudder = torch.tensor([[trim.controls["de"], 0.0, 0.5]])  # clipped to 30 deg
    for action, steps in ((hold_trim, round(HOLD_S / PERIOD) + 1), (full_rudder, 20)):
        for _ in range(steps):
            td["action"] = action
            td = step_mdp(env.step(td))
    # 1 s of full rudder: sideslip far beyond 2 deg, so the condition no longer holds ...
    assert td["cond_time"].item() == -1.0
    assert abs(td["reward_terms", "beta_err"].item()) > RecoveryCriteria().beta
    # ... but the recovery already happened and its record is kept
    assert td["recovered"].item()
    assert td["time_to_recover"].item() == 0.0
