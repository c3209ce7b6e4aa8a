"""Surface-rate actions (``net.action=rate``) and the observed last command
(``net.action=position_observed``): the maps against hand-computed values, the transforms on the
real env (their specs, the position flown, the command observed), and the policy-side adapters
flying a position env exactly as the transformed env flies."""

from __future__ import annotations

import math

import pytest
import torch
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.policies.networks import ObservedCommand, RateCommand, command_policy
from harv_torchrl.transforms.surface_rate import (
    LastCommandObservation,
    SurfaceRateAction,
    command_transform,
    find_command_transform,
    limits,
    rate_command,
    rate_label,
    with_commands,
)

DEG = math.pi / 180
LIM = limits(dtype=torch.float64)


def test_the_limits_are_the_harvs():
    # stabilator 40, aileron 100, rudder 82 deg/s; travel -25..+10, +/-25, +/-30 deg
    assert LIM["rate"].tolist() == pytest.approx([40 * DEG, 100 * DEG, 82 * DEG])
    assert LIM["lo"].tolist() == pytest.approx([-25 * DEG, -25 * DEG, -30 * DEG])
    assert LIM["hi"].tolist() == pytest.approx([10 * DEG, 25 * DEG, 30 * DEG])
    assert LIM["u_max"].tolist() == pytest.approx([25 * DEG, 25 * DEG, 30 * DEG])


def test_a_rate_moves_the_command_by_one_period_within_the_rate_and_travel():
    prev = torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.4, -0.5]], dtype=torch.float64)
    rate = torch.tensor([[0.5, -10.0, 1.0], [-0.5, 1.0, -1.0]], dtype=torch.float64)
    got = rate_command(prev, rate, 0.1, LIM)
    # row 0: 0.05 rad; the aileron's -10 rad/s clipped to -100 deg/s -> -10 deg; 0.1 rad
    # row 1: -0.05; 0.4 + 0.1 = 0.5 past +25 deg -> 25 deg; -0.6 past -30 deg -> -30 deg
    want = [[0.05, -10 * DEG, 0.1], [-0.05, 25 * DEG, -30 * DEG]]
    assert got.tolist() == [pytest.approx(r) for r in want]


def test_the_label_is_the_rate_that_reaches_a_command():
    prev = torch.tensor([[0.1, -0.2, 0.0]], dtype=torch.float64)
    near = torch.tensor([[0.12, -0.25, 0.1]], dtype=torch.float64)  # within a period's reach
    a = rate_label(near, prev, 0.1, LIM)
    assert a.tolist()[0] == pytest.approx([0.2, -0.5, 1.0])
    assert torch.allclose(rate_command(prev, a, 0.1, LIM), near)
    # a bang-bang command's label is the rate limit, as the rate-limited actuator flies it
    far = torch.tensor([[-0.4, 0.4, -0.5]], dtype=torch.float64)
    assert rate_label(far, prev, 0.1, LIM).tolist()[0] == pytest.approx(
        (LIM["rate"] * torch.tensor([-1.0, 1.0, -1.0], dtype=torch.float64)).tolist()
    )


def test_the_observation_gains_the_command_in_units_of_the_largest_deflection():
    obs = torch.arange(11.0, dtype=torch.float64).view(1, 11)
    prev = torch.tensor([[-25 * DEG, 12.5 * DEG, 30 * DEG]], dtype=torch.float64)
    got = with_commands(obs, prev, LIM)
    assert got.shape == (1, 14) and torch.equal(got[:, :11], obs)
    assert got[0, 11:].tolist() == pytest.approx([-1.0, 0.5, 1.0])


def _env(n=3, seed=0, **kw):
    kw = {"actuator": "rate_limited"} | kw
    return HarvSpinEnv(num_envs=n, reset_mode="upset", seed=seed, control_period=0.1, **kw)


def test_the_transformed_env_commands_rates_and_flies_their_integral():
    env = TransformedEnv(_env(), SurfaceRateAction(0.1))
    assert find_command_transform(env) is env.transform
    check_env_specs(env)
    spec = env.action_spec_unbatched
    assert spec.space.high.tolist() == pytest.approx(LIM["rate"].float().tolist())
    assert spec.space.low.tolist() == pytest.approx((-LIM["rate"]).float().tolist())
    assert env.observation_spec["observation"].shape[-1] == 14
    assert env.observation_spec["privileged"].shape[-1] == 16
    torch.manual_seed(0)
    r = env.rollout(20)  # random rates within the limits
    rate, applied = r["action"], r["next", "applied_action"]
    prev = torch.cat((r["prev_action"][:, :1], applied[:, :-1]), 1)
    assert torch.equal(r["prev_action"], prev)
    # the rollout keeps the policy's rates; the env flew their integral, clipped to travel
    lim = limits(dtype=torch.float32)
    assert torch.allclose(applied, rate_command(prev, rate, 0.1, lim))
    # the rate-limited actuator follows a rate-bounded command exactly, period by period
    assert torch.allclose(r["next", "surfaces"], applied, atol=1e-6)
    # each observation ends with the command last applied, in units of the largest deflection
    assert torch.allclose(r["next", "observation"][..., 11:], applied / lim["u_max"])
    # and starts with the env's own eleven
    nxt = r["next"]
    assert torch.equal(nxt["observation"][..., :1], nxt["flight", "V"])
    assert torch.equal(nxt["observation"][..., 8:11], nxt["target"])


def test_the_observed_command_transform_keeps_the_position_action():
    env = TransformedEnv(_env(), LastCommandObservation())
    assert find_command_transform(env) is env.transform and env.transform.action == (
        "position_observed"
    )
    check_env_specs(env)
    base = _env()
    assert env.action_spec_unbatched == base.action_spec_unbatched  # surface positions, rad
    assert env.observation_spec["observation"].shape[-1] == 14
    assert env.observation_spec["privileged"].shape[-1] == 16
    torch.manual_seed(0)
    r = env.rollout(20)  # random positions
    applied = r["next", "applied_action"]
    assert torch.equal(applied, r["action"])  # the action is flown as it is
    lim = limits(dtype=torch.float32)
    assert torch.allclose(r["next", "observation"][..., 11:], applied / lim["u_max"])
    assert torch.allclose(r["observation"][:, 1:, 11:], applied[:, :-1] / lim["u_max"])


def test_the_command_transform_and_policy_follow_net_action():
    assert command_transform("position", 0.1) is None
    assert type(command_transform("position_observed", 0.1)) is LastCommandObservation
    rates = command_transform("rate", 0.2, 3.0)
    assert type(rates) is SurfaceRateAction and (rates.control_period, rates.rate_scale) == (
        0.2,
        3.0,
    )
    policy = torch.nn.Identity()
    assert command_policy(policy, "position", None) is policy
    assert type(command_policy(policy, "position_observed", None)) is ObservedCommand
    assert type(command_policy(policy, "rate", 0.1)) is RateCommand
    with pytest.raises(ValueError, match=r"net.action='speed' is not one of"):
        command_transform("speed", 0.1)
    with pytest.raises(ValueError, match=r"net.action='speed' is not one of"):
        command_policy(policy, "speed", 0.1)
    with pytest.raises(ValueError, match="needs the control period"):
        command_policy(policy, "rate", None)


class _Linear(torch.nn.Module):
    """A fixed linear rate policy of the extended observation (a stand-in network)."""

    def __init__(self):
        super().__init__()
        g = torch.Generator().manual_seed(3)
        self.w = torch.randn(14, 3, generator=g) * 0.3

    def forward(self, td):
        return td.set("action", torch.tanh(td["observation"] @ self.w) * 2.0)


class _Clipped(torch.nn.Module):
    """The stand-in's output as surface positions inside travel."""

    def __init__(self, policy):
        super().__init__()
        self.policy = policy

    def forward(self, td):
        a = self.policy(td)["action"] * 0.2
        lim = limits(dtype=a.dtype)
        return td.set("action", torch.maximum(torch.minimum(a, lim["hi"]), lim["lo"]))


@pytest.mark.parametrize("scale", [1.0, 3.0])
def test_the_adapter_flies_a_position_env_as_the_transformed_env_flies(scale):
    policy = _Linear()
    env = TransformedEnv(_env(seed=5, actuator="ideal"), SurfaceRateAction(0.1, scale))
    assert env.action_spec_unbatched.space.high.tolist() == pytest.approx(
        (scale * LIM["rate"]).float().tolist()
    )
    inside = env.rollout(30, policy)
    outside = _env(seed=5, actuator="ideal").rollout(30, RateCommand(policy, 0.1, scale))
    assert torch.allclose(inside["next", "applied_action"], outside["next", "applied_action"])
    assert torch.allclose(inside["next", "plant_state"], outside["next", "plant_state"])
    assert torch.allclose(inside["action"], outside["rate"])  # the rate each flew
    # the same for the observed command: a position policy of the 14 entries
    observed = _env(seed=5, actuator="ideal").rollout(30, ObservedCommand(_Clipped(policy)))
    env = TransformedEnv(_env(seed=5, actuator="ideal"), LastCommandObservation())
    flown = env.rollout(30, _Clipped(policy))
    assert torch.allclose(observed["next", "applied_action"], flown["next", "applied_action"])
    assert torch.allclose(observed["next", "plant_state"], flown["next", "plant_state"])
    steps = (outside["next", "applied_action"] - outside["prev_action"]).abs()
    lim = limits(dtype=torch.float32)
    assert bool((steps <= scale * lim["rate"] * 0.1 + 1e-6).all())
    # the policy's +/-2 rad/s reach the stabilator's 40 deg/s limit, and past it at scale 3
    assert bool((steps[..., 0] > 0.9 * lim["rate"][0] * 0.1).any())
    assert bool((steps[..., 0] > 1.1 * lim["rate"][0] * 0.1).any()) == (scale > 1)


def test_a_bad_period_scale_or_a_throttle_is_refused():
    with pytest.raises(ValueError, match=r"control_period=0 must be > 0 s"):
        SurfaceRateAction(0)
    with pytest.raises(ValueError, match=r"rate_scale=0 must be in \(0, 100.0\]"):
        SurfaceRateAction(0.1, 0)
    with pytest.raises(ValueError, match="env.throttle=true is not available with net.action"):
        TransformedEnv(_env(throttle=True), SurfaceRateAction(0.1)).action_spec  # noqa: B018
    with pytest.raises(ValueError, match="not available with net.action=position_observed"):
        TransformedEnv(_env(throttle=True), LastCommandObservation()).action_spec  # noqa: B018
