"""Contracts for bad input and for how episodes end.

Actions: non-finite commands raise; out-of-bound commands are clipped to the paper's limits
(stabilator [-25, 10] deg, aileron +/-25 deg, rudder +/-30 deg) and the clipped command is what
``"applied_action"`` logs. States: a row whose state becomes non-finite terminates alone with
``Termination.NUMERICAL``. Envelope: alpha in [-14, 90] deg, V in [60, 1500] ft/s, h >= 0; leaving
it terminates with the matching reason and the env reward ``-failure_penalty``; ``max_seconds``
truncates.
"""

from __future__ import annotations

import re

import pytest
import torch
from torchrl.envs.utils import step_mdp

from harv_torchrl.dynamics import DEG
from harv_torchrl.envs import Envelope, HarvSpinEnv, Termination
from harv_torchrl.envs.terms import termination

from ._states import at_state

ZERO = torch.zeros(1, 3)


def step_once(env: HarvSpinEnv, action: torch.Tensor, td=None):
    td = env.reset() if td is None else td
    td["action"] = action
    return env.step(td)["next"]


# ---------------------------------------------------------------------------- actions
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_action_raises_value_error_naming_it(bad):
    env = HarvSpinEnv(num_envs=3, reset_mode="upset", seed=0)
    action = torch.zeros(3, 3)
    action[1, 2] = bad
    with pytest.raises(ValueError, match=r"action must be finite.*env indices \[1\]"):
        step_once(env, action)


def test_out_of_bound_action_is_clipped_and_logged_as_applied_action():
    env = HarvSpinEnv(num_envs=2, reset_mode="upset", upsets=at_state(), seed=0)
    action = torch.tensor(
        [
            [1.0, -1.0, 2.0],  # beyond: de > 10, da < -25, dr > 30 deg
            [-0.1, 0.1, -0.1],
        ]
    )  # inside: passes unchanged
    nxt = step_once(env, action)
    clipped = torch.tensor([[10 * DEG, -25 * DEG, 30 * DEG], [-0.1, 0.1, -0.1]])
    torch.testing.assert_close(nxt["applied_action"], clipped)
    torch.testing.assert_close(nxt["surfaces"], clipped)  # ideal actuator: surfaces = command
    torch.testing.assert_close(nxt["prev_action"], clipped)


def test_rate_limited_surface_moves_at_most_rate_times_control_period():
    # Stabilator rate limit 40 deg/s, control period 0.05 s: 40 * 0.05 = 2 deg per step toward
    # the (clipped) 10 deg command from neutral; the command itself is still logged in full.
    env = HarvSpinEnv(
        num_envs=1, reset_mode="upset", upsets=at_state(), actuator="rate_limited", seed=0
    )
    nxt = step_once(env, torch.tensor([[0.5, 0.0, 0.0]]))
    torch.testing.assert_close(nxt["surfaces"], torch.tensor([[2 * DEG, 0.0, 0.0]]))
    torch.testing.assert_close(nxt["applied_action"], torch.tensor([[10 * DEG, 0.0, 0.0]]))


# ---------------------------------------------------------------------------- states
def test_non_finite_state_terminates_only_that_row_as_numerical():
    env = HarvSpinEnv(num_envs=3, reset_mode="upset", seed=0)
    td = env.reset()
    clean = step_once(env, torch.zeros(3, 3), td.clone())
    td["plant_state"][1, 10] = float("nan")  # north position of row 1
    nxt = step_once(env, torch.zeros(3, 3), td)

    assert nxt["termination_reason"].flatten().tolist() == [0, int(Termination.NUMERICAL), 0]
    assert nxt["terminated"].flatten().tolist() == [False, True, False]
    assert nxt["reward"][1].item() == -env.failure_penalty
    others = [0, 2]
    assert torch.isfinite(nxt["plant_state"][others]).all()
    torch.testing.assert_close(
        nxt["plant_state"][others], clean["plant_state"][others], rtol=0, atol=0
    )


def test_diverging_dynamics_terminate_that_row_as_numerical_and_keep_its_last_state():
    env = HarvSpinEnv(num_envs=3, reset_mode="upset", seed=0)
    td = env.reset()
    td["plant_state"][1, 3] = 1e15  # p = 1e15 rad/s: the RK4 stages overflow to inf, then NaN
    x0 = td["plant_state"].clone()
    nxt = step_once(env, torch.zeros(3, 3), td)
    assert nxt["termination_reason"].flatten().tolist() == [0, int(Termination.NUMERICAL), 0]
    assert torch.equal(nxt["plant_state"][1], x0[1])
    assert torch.isfinite(nxt["observation"]).all()


# ---------------------------------------------------------------------------- constructor
@pytest.mark.parametrize(
    ("kwargs", "named"),
    [
        (
            dict(reset_mode="spinning"),
            "reset_mode='spinning' is not one of ('spin', 'upset', 'departure', 'mixed', 'states')",
        ),
        (dict(control_period=0.025), "control_period=0.025 must be a positive multiple of dt=0.01"),
        (dict(control_period=0.05, dt=0.02), "control_period=0.05"),
        (dict(actuator="servo"), "actuator='servo'"),
        (dict(integrator="rk45"), "integrator='rk45'"),
        (dict(num_envs=0), "num_envs must be in [1, 1e+06], got 0"),
        (dict(num_envs="4"), "num_envs must be an integer, got '4'"),
        (dict(max_seconds=0.0), "max_seconds must be in (0, 3600], got 0.0"),
        (dict(throttle="yes"), "throttle must be true or false, got 'yes'"),
        (dict(param_spread={"wing": 0.1}), "['wing']"),
    ],
)
def test_constructor_rejects_bad_values_and_names_them(kwargs, named):
    kwargs = {"reset_mode": "upset"} | kwargs
    with pytest.raises(ValueError, match=re.escape(named)):
        HarvSpinEnv(**kwargs)


# ---------------------------------------------------------------------------- termination
def test_first_matching_termination_reason_wins():
    # rows: inside; below ground only; alpha 95 deg and below ground; V 50 ft/s and alpha 95 deg;
    # non-finite and everything else wrong. Precedence: numerical, alpha, airspeed, ground.
    V = torch.tensor([[300.0], [300.0], [300.0], [50.0], [50.0]])
    alpha = torch.tensor([[0.1], [0.1], [95 * DEG], [95 * DEG], [95 * DEG]])
    h = torch.tensor([[100.0], [-1.0], [-1.0], [-1.0], [-1.0]])
    finite = torch.tensor([[True], [True], [True], [True], [False]])
    reason = termination(V, alpha, h, finite, Envelope())
    T = Termination
    assert reason.flatten().tolist() == [
        T.NONE,
        T.GROUND,
        T.ALPHA_ENVELOPE,
        T.ALPHA_ENVELOPE,
        T.NUMERICAL,
    ]


@pytest.mark.parametrize(
    ("start", "reason", "left_envelope"),
    [
        # 5 ft up, descending at 300 sin(30 deg) = 150 ft/s: 7.5 ft lost in the first 0.05 s
        (dict(h=5.0, gamma=-30 * DEG), Termination.GROUND, lambda f: f["h"] < 0),
        # alpha 89 deg pitching up at 2 rad/s: about +5 deg in 0.05 s
        (dict(alpha=89 * DEG, q=2.0), Termination.ALPHA_ENVELOPE, lambda f: f["alpha"] > 90 * DEG),
        (
            dict(alpha=-13 * DEG, q=-2.0),
            Termination.ALPHA_ENVELOPE,
            lambda f: f["alpha"] < -14 * DEG,
        ),
        # 61 ft/s climbing at 60 deg: g sin(60 deg) ~ 28 ft/s^2 of deceleration
        (dict(V=61.0, alpha=5 * DEG, gamma=60 * DEG), Termination.AIRSPEED, lambda f: f["V"] < 60),
        # 1499 ft/s in an 80 deg dive accelerates past 1500 ft/s within a few steps
        (dict(V=1499.0, alpha=0.0, gamma=-80 * DEG), Termination.AIRSPEED, lambda f: f["V"] > 1500),
    ],
    ids=["ground", "alpha_high", "alpha_low", "airspeed_low", "airspeed_high"],
)
def test_leaving_the_envelope_terminates_with_reason_and_failure_penalty(
    start, reason, left_envelope
):
    env = HarvSpinEnv(
        num_envs=1, reset_mode="upset", upsets=at_state(**start), failure_penalty=250.0, seed=0
    )
    td = env.reset()
    for _ in range(4):
        td["action"] = ZERO
        td = env.step(td)
        nxt = td["next"]
        if nxt["done"].any():
            break
        assert nxt["reward"].item() == 0.0  # inside the envelope the env's own reward is 0
        td = step_mdp(td)
    assert Termination(nxt["termination_reason"].item()) is reason
    assert nxt["terminated"].item() and nxt["done"].item() and not nxt["truncated"].item()
    assert left_envelope(nxt["flight"]).item()
    assert nxt["reward"].item() == -250.0
    assert nxt["reward_terms", "failure"].item() == 1.0


def _end_of(mode: str, start: dict, *, recovered: bool = False):
    """(reason, terminated, truncated, reward, failure term) of the step that ends a flight
    from ``start``; ``recovered`` pre-sets the recovered latch."""
    from harv_torchrl.envs import UpsetDistribution

    state = (
        dict(V=300.0, alpha=10 * DEG, beta=0.0, p=0.0, q=0.0, r=0.0, mu=0.0, gamma=0.0, h=10_000.0)
        | start
    )
    env = HarvSpinEnv(
        num_envs=1,
        reset_mode="upset",
        ground=mode,
        seed=0,
        upsets=UpsetDistribution(**{k: (v, v) for k, v in state.items()}),
    )
    td = env.reset()
    td["recovered"] = torch.tensor([[recovered]])
    for _ in range(4):
        nxt = step_once(env, ZERO, td)
        if nxt["done"].any():
            break
        td = nxt
    return (
        Termination(nxt["termination_reason"].item()),
        nxt["terminated"].item(),
        nxt["truncated"].item(),
        nxt["reward"].item(),
        nxt["reward_terms", "failure"].item(),
    )


GROUND_HIT = dict(h=5.0, gamma=-30 * DEG)  # as the "ground" case above
FAIL_GROUND = (Termination.GROUND, True, False, -1000.0, 1.0)
CUT_GROUND = (Termination.GROUND, False, True, 0.0, 0.0)


@pytest.mark.parametrize(
    ("mode", "recovered", "expected"),
    [
        ("terminate", False, FAIL_GROUND),
        ("terminate", True, FAIL_GROUND),
        ("truncate", False, CUT_GROUND),
        ("truncate", True, CUT_GROUND),
        ("truncate_recovered", False, FAIL_GROUND),
        ("truncate_recovered", True, CUT_GROUND),
    ],
)
def test_ground_modes_decide_whether_impact_is_a_failure(mode, recovered, expected):
    assert _end_of(mode, GROUND_HIT, recovered=recovered) == expected


@pytest.mark.parametrize("mode", ["truncate", "truncate_recovered"])
def test_ground_modes_leave_other_envelope_exits_failures(mode):
    # alpha 89 deg pitching up leaves the alpha envelope, recovered or not
    assert _end_of(mode, dict(alpha=89 * DEG, q=2.0), recovered=True) == (
        Termination.ALPHA_ENVELOPE,
        True,
        False,
        -1000.0,
        1.0,
    )


def test_unknown_ground_mode_is_rejected_naming_the_choices():
    with pytest.raises(
        ValueError,
        match=r"ground='bounce' is not one of \('terminate', "
        r"'truncate', 'truncate_recovered'\)",
    ):
        HarvSpinEnv(ground="bounce")


def test_max_seconds_truncates_without_terminating():
    # 0.2 s at 0.05 s per step: steps 1-3 go on, step 4 truncates.
    env = HarvSpinEnv(num_envs=2, reset_mode="upset", upsets=at_state(), max_seconds=0.2, seed=0)
    td = env.reset()
    flags = []
    for _ in range(4):
        td["action"] = torch.zeros(2, 3)
        td = env.step(td)
        nxt = td["next"]
        flags.append(
            (
                nxt["done"].all().item(),
                nxt["truncated"].all().item(),
                nxt["terminated"].any().item(),
            )
        )
        td = step_mdp(td)
    assert flags == [(False, False, False)] * 3 + [(True, True, False)]
    assert (nxt["termination_reason"] == Termination.NONE).all()
    assert (nxt["reward"] == 0).all()


def test_episode_lasts_exactly_max_seconds_over_control_period_steps():
    # 2 s at 0.01 s per action is 200 steps. Time summed in float32 step by step reaches only
    # 1.99999 s after 200 additions of 0.01, which once truncated a step late (201).
    env = HarvSpinEnv(
        num_envs=1,
        reset_mode="upset",
        upsets=at_state(),
        control_period=0.01,
        max_seconds=2.0,
        seed=0,
    )
    roll = env.rollout(250, policy=lambda td: td.set("action", ZERO.clone()))
    assert roll.shape == torch.Size([1, 200])
    assert roll["next", "truncated"][0, -1].item()
    assert not roll["next", "done"][0, :-1].any()
    assert roll["next", "time"][0, -1].item() == pytest.approx(2.0, abs=1e-6)


def test_stagger_start_gives_first_episodes_random_lengths_then_full_ones():
    # 0.5 s episodes of 0.1 s periods: first limits uniform in 1..5 periods, later ones all 5.
    from harv_torchrl.envs import UpsetDistribution

    level = dict(
        V=400.0, alpha=5 * DEG, beta=0.0, p=0.0, q=0.0, r=0.0, mu=0.0, gamma=0.0, h=10_000.0
    )
    env = HarvSpinEnv(
        num_envs=64,
        reset_mode="upset",
        seed=3,
        control_period=0.1,
        dt=0.01,
        max_seconds=0.5,
        stagger_start=True,
        upsets=UpsetDistribution(**{k: (v, v) for k, v in level.items()}),
    )
    td = env.reset()
    first = td["time_limit"].flatten()
    assert set(first.tolist()) <= {1.0, 2.0, 3.0, 4.0, 5.0} and len(set(first.tolist())) > 1
    ends = []
    for _ in range(5):
        td["action"] = torch.zeros(64, 3)
        td = env.step(td)
        assert not td["next", "terminated"].any()  # benign level flight
        ends.append(td["next", "truncated"].flatten())
        td = step_mdp(td)
    ended_at = torch.stack(ends).float().argmax(0) + 1  # the step at which each was truncated
    assert torch.equal(ended_at.float(), first)
    fresh = env.reset(td.set("_reset", torch.ones(64, 1, dtype=torch.bool)))
    assert (fresh["time_limit"] == 5).all()


def test_unknown_compile_mode_is_rejected_naming_the_choices():
    with pytest.raises(
        ValueError,
        match=r"compile_plant='fast' is not one of \(False, True, "
        r"'default', 'reduce-overhead'",
    ):
        HarvSpinEnv(compile_plant="fast")
