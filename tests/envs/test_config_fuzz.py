"""Fuzzing over random env configurations (Hypothesis): reset modes, actuators, parameter
spread, ground modes, control periods, observation noise, action delay and the throttle, with
random in-bound and far out-of-bound commands and one aircraft fed a NaN command. Every step
gives finite observations, rewards and reward terms, valid termination reasons, and the
poisoned aircraft never contaminates the others. ``-m slow`` runs the 10,000-episode variant."""

from __future__ import annotations

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from torchrl.envs import TransformedEnv

from harv_torchrl.envs import HarvSpinEnv, Termination
from harv_torchrl.envs.options import GROUND_MODES
from harv_torchrl.transforms import reward_transforms

N = 4
configs = st.fixed_dictionaries(
    {
        "reset_mode": st.sampled_from(["spin", "upset", "departure", "mixed"]),
        "actuator": st.sampled_from(["ideal", "rate_limited"]),
        "param_spread": st.one_of(
            st.none(),
            st.fixed_dictionaries(
                {"coef": st.floats(0, 0.3), "mass": st.floats(0, 0.3), "inertia": st.floats(0, 0.3)}
            ),
        ),
        "ground": st.sampled_from(GROUND_MODES),
        "control_period": st.sampled_from([0.01, 0.05, 0.1]),
        "obs_noise": st.sampled_from([0.0, 1.0, 5.0]),
        "action_delay": st.sampled_from([0, 1]),
        "throttle": st.booleans(),
        "target_alpha": st.one_of(st.none(), st.floats(-0.08, 0.7)),
        "seed": st.integers(0, 2**31 - 1),
    }
)
REASONS = {int(r) for r in Termination}


def _env(cfg: dict, n: int = N) -> TransformedEnv:
    base = HarvSpinEnv(
        num_envs=n,
        bank_size=2,
        departure_bank_size=8,
        handover_noise=0.5,
        max_seconds=2.0,
        validate_actions=False,
        **cfg,
    )
    return TransformedEnv(base, reward_transforms("pbrs", altitude={"weight": 0.02}))


def fly(cfg: dict, commands: torch.Tensor, poison: int) -> int:
    """Step with ``commands`` ``(steps, N, 3 or more)`` (the env's first ``n_act`` columns: 4
    with the throttle), NaN for aircraft ``poison``, resetting ended episodes as a collector
    does; check every step; returns the number of episodes the other aircraft finished."""
    n = commands.shape[1]
    env = _env(cfg, n)
    commands = commands[..., : env.base_env.n_act]
    td = env.reset()
    others = torch.arange(n) != poison
    episodes, poisoned = 0, 0
    for a in commands:
        a = a.clone()
        a[poison] = float("nan")
        td, root = env.step_and_maybe_reset(td.set("action", a))
        nxt = td["next"]
        for key in ("observation", "reward", "privileged"):
            assert torch.isfinite(nxt[key][others]).all(), key
        for k, v in nxt["reward_terms"].items():
            assert torch.isfinite(v[others]).all(), k
        assert set(nxt["termination_reason"].flatten().tolist()) <= REASONS
        # the NaN command ends the poisoned aircraft's episode as numerical (with a one-period
        # delay, one step later), nobody else's
        hit = int(nxt["termination_reason"][poison]) == int(Termination.NUMERICAL)
        assert hit or cfg["action_delay"] == 1
        poisoned += hit
        assert (nxt["termination_reason"][others] != int(Termination.NUMERICAL)).all()
        assert torch.isfinite(nxt["plant_state"]).all()  # it keeps its last finite state
        episodes += int(nxt["done"][others].sum())
        td = root
    assert poisoned >= (len(commands) - 1) // 2
    return episodes


@settings(max_examples=12, deadline=None, database=None)
@given(
    cfg=configs,
    scale=st.sampled_from([0.3, 1.0, 10.0]),
    poison=st.integers(0, N - 1),
    data=st.data(),
)
def test_random_configs_and_commands_stay_finite_and_isolated(cfg, scale, poison, data):
    steps = 3
    g = torch.Generator().manual_seed(data.draw(st.integers(0, 2**31 - 1)))
    commands = scale * (2 * torch.rand(steps, N, 4, generator=g) - 1)
    fly(cfg, commands, poison)


@pytest.mark.slow
def test_ten_thousand_random_episodes():
    """40 random configurations x 63 clean aircraft x 8 s of 2 s episodes, one aircraft
    poisoned with NaN commands in each: more than 10,000 episodes (docs/training.md: the count)."""
    import random

    rng = random.Random(0)
    n, episodes = 64, 0
    for i in range(40):
        cfg = {
            "reset_mode": rng.choice(["spin", "upset", "departure", "mixed"]),
            "actuator": rng.choice(["ideal", "rate_limited"]),
            "param_spread": rng.choice([None, {"coef": 0.2, "mass": 0.2, "inertia": 0.2}]),
            "ground": rng.choice(GROUND_MODES),
            "control_period": rng.choice([0.05, 0.1]),
            "obs_noise": rng.choice([0.0, 1.0]),
            "action_delay": rng.choice([0, 1]),
            "target_alpha": rng.choice([None, 0.3]),
            "seed": i,
        }
        steps = round(8.0 / cfg["control_period"])
        g = torch.Generator().manual_seed(i)
        commands = 2 * (2 * torch.rand(steps, n, 3, generator=g) - 1)
        episodes += fly(cfg, commands, i % n)
    print(f"{episodes} episodes")
    assert episodes >= 10_000
