"""Property contracts over random initial states and random commands (Hypothesis).

From anywhere inside the envelope (alpha in [-14, 90] deg, V in [60, 1500] ft/s, h > 0), with
any finite command (far beyond the surface limits included), every step returns a finite
observation and reward for every aircraft, or terminates that aircraft: never a NaN. Terminated
aircraft are reset as in a rollout (``step_and_maybe_reset``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from torchrl.envs import TransformedEnv

from harv_torchrl.dynamics import DEG, wind_to_body
from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.transforms import reward_transforms

N = 3
STEPS = 4
PROPERTY = settings(max_examples=20, deadline=None, database=None)

commands = arrays(np.float32, (STEPS, N, 3), elements=st.floats(-3.0, 3.0, width=32))


@pytest.fixture(scope="module")
def env():
    base = HarvSpinEnv(
        num_envs=N,
        reset_mode="upset",
        target_alpha=None,
        param_spread={"coef": 0.2, "mass": 0.1, "inertia": 0.1},
        seed=0,
    )
    return TransformedEnv(base, reward_transforms("pbrs_smooth"))


def check_steps(env: TransformedEnv, td, actions: np.ndarray) -> None:
    lo, hi = env.action_spec.space.low, env.action_spec.space.high
    for a in actions:
        td["action"] = torch.from_numpy(a)
        out, td = env.step_and_maybe_reset(td)
        nxt = out["next"]
        finite = torch.isfinite(nxt["observation"]).all(-1, keepdim=True)
        assert (finite | nxt["terminated"]).all()
        assert not torch.isnan(nxt["observation"]).any()
        assert torch.isfinite(nxt["reward"]).all()
        applied = nxt["applied_action"]
        assert ((applied >= lo) & (applied <= hi)).all()


@PROPERTY
@given(seed=st.integers(0, 2**31 - 1), actions=commands)
def test_random_upsets_and_commands_never_produce_nan(env, seed, actions):
    env.set_seed(seed)
    check_steps(env, env.reset(), actions)


wind_state = st.tuples(
    st.floats(80.0, 1400.0),  # V, ft/s
    st.floats(-12 * DEG, 88 * DEG),  # alpha
    st.floats(-30 * DEG, 30 * DEG),  # beta
    *[st.floats(-3.0, 3.0)] * 3,  # p, q, r, rad/s
    st.floats(-math.pi, math.pi),  # mu
    st.floats(-math.pi / 2, math.pi / 2),  # gamma
    st.floats(-math.pi, math.pi),  # chi
    st.floats(2_000.0, 40_000.0),  # h, ft
)


@PROPERTY
@given(states=st.lists(wind_state, min_size=N, max_size=N), actions=commands)
def test_any_state_inside_the_envelope_steps_without_nan(env, states, actions):
    td = env.reset()
    td["plant_state"] = wind_to_body(torch.tensor(states, dtype=torch.float64)).float()
    check_steps(env, td, actions)
