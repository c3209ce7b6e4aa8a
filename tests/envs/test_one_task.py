"""The task is written once (:mod:`harv_torchrl.xp`): the same functions run on a batch of
tensors and on one aircraft's floats, and agree row by row. Here on states chosen to reach
every branch (the envelope, the ground under each ``ground`` option, a non-finite state, the
recovered condition entered, held and latched), with the same plant outputs on both sides, so
only the task's own arithmetic is compared."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from harv_torchrl.dynamics import DEG, flight_outputs
from harv_torchrl.envs import TERM_NAMES, EnvOptions, UpsetDistribution, sample_upsets
from harv_torchrl.envs.single import scalars
from harv_torchrl.envs.task import command, step_tail
from harv_torchrl.transforms import reward_transforms
from harv_torchrl.transforms.reward_term import Transition
from harv_torchrl.xp import SCALAR

N = 64


def _outputs(x: np.ndarray) -> np.ndarray:
    return flight_outputs(torch.from_numpy(x)[None])[0].numpy()


def _states(gen: torch.Generator):
    """``N`` states before and after a period: near the recovered condition (so that it holds
    for some rows), some below the ground or outside the envelope, one non-finite."""
    near = UpsetDistribution(
        V=(50.0, 700.0),
        alpha=(-20 * DEG, 95 * DEG),
        beta=(-3 * DEG, 3 * DEG),
        p=(-0.15, 0.15),
        q=(-0.15, 0.15),
        r=(-0.15, 0.15),
        mu=(-8 * DEG, 8 * DEG),
        gamma=(-60 * DEG, 10 * DEG),
        h=(-300.0, 3_000.0),
    )
    x0 = sample_upsets(N, gen, near, dtype=torch.float64)
    slow = dataclasses.replace(near, V=(30.0, 55.0), alpha=(0.0, 20 * DEG), h=(500.0, 900.0))
    x0[1:4] = sample_upsets(3, gen, slow, dtype=torch.float64)  # too slow, inside the rest
    banked = dataclasses.replace(near, mu=(170 * DEG, 179 * DEG))
    x0[4:8] = sample_upsets(4, gen, banked, dtype=torch.float64)  # mu - mu_d wraps (below)
    x = x0 + 1e-3 * torch.randn(N, 13, generator=gen, dtype=torch.float64)
    x[0, 0] = math.nan
    r = lambda *s: torch.rand(*s, generator=gen, dtype=torch.float64)  # noqa: E731
    periods = torch.randint(0, 30, (N, 1), generator=gen).double()
    held = torch.randint(0, 25, (N, 1), generator=gen).double()
    held = torch.where(r(N, 1) < 0.4, -1.0, held)  # -1: outside the condition before
    latch = {
        "cond_time": torch.where(held < 0, -1.0, held * 0.1),
        "cond_start_t": periods * 0.1 - held.clamp_min(0) * 0.1,
        "cond_start_h": 2_000.0 + 100 * r(N, 1),
        "recovered": r(N, 1) < 0.3,
        "time_to_recover": torch.where(r(N, 1) < 0.3, 1.5, -1.0),
        "altitude_lost": torch.where(r(N, 1) < 0.3, 400.0, -1.0),
    }
    target = torch.cat((0.3 * r(N, 1), torch.zeros(N, 2, dtype=torch.float64)), -1)
    alpha = flight_outputs(x)[:, 1]
    target[8:, 0] = alpha[8:] + (2 * r(N - 8) - 1) * DEG  # most of these within 2 deg
    target[4:8, 2] = -30 * DEG
    u = (2 * r(N, 3) - 1) * 0.4
    return dict(
        x=x,
        x0=x0,
        time=periods * 0.1,
        time_limit=torch.full((N, 1), 20.0, dtype=torch.float64),
        latch=latch,
        target=target,
        h0=torch.full((N, 1), 3_000.0, dtype=torch.float64),
        surfaces=u,
        cmd=u + 0.01,
        prev_action=u - 0.02,
        throttle=r(N, 1),
    )


def _row(value, i: int):
    if isinstance(value, dict):
        return {k: _row(v, i) for k, v in value.items()}
    v = value[i]
    return v.numpy().copy() if v.numel() > 1 else v.item()


def _assert_row_equal(batched, one, i: int, path=()) -> None:
    if isinstance(batched, dict):
        assert set(batched) == set(one), path
        for k in batched:
            _assert_row_equal(batched[k], one[k], i, path + (k,))
        return
    b = batched[i]
    if b.dtype in (torch.bool, torch.int64):
        assert b.item() == one and type(one) in (bool, int), (i, path, b, one)
        return
    np.testing.assert_allclose(
        np.atleast_1d(one), b.numpy(), rtol=1e-12, atol=1e-12, err_msg=str((i, path))
    )


@pytest.mark.parametrize("ground", ["terminate", "truncate", "truncate_recovered"])
def test_the_step_on_floats_is_the_step_on_tensors_row_by_row(ground):
    opts = EnvOptions(control_period=0.1, ground=ground, throttle=True, max_seconds=2.0)
    s = _states(torch.Generator().manual_seed(0))
    u_max = torch.tensor([25 * DEG, 25 * DEG, 30 * DEG], dtype=torch.float64)
    args = ("x", "x0", "time", "time_limit", "latch", "target", "h0", "surfaces", "cmd",
            "prev_action", "throttle")  # fmt: skip
    batched = step_tail(opts, *(s[k] for k in args), u_max)
    reasons = set(batched["reason"].flatten().tolist())
    assert reasons == {0, 1, 2, 3, 4}, reasons  # every termination branch is taken
    newly = batched["latch"]["recovered"] & ~s["latch"]["recovered"]
    assert newly.any() and (batched["latch"]["cond_time"] == 0).any()  # latched, and entered
    assert batched["terminated"].any() and batched["truncated"].any()
    for i in range(N):
        one = step_tail(
            opts, *(_row(s[k], i) for k in args), u_max.numpy(), xp=SCALAR, outputs=_outputs
        )
        _assert_row_equal(batched, one, i)


def test_the_command_on_floats_is_the_command_on_tensors():
    opts = EnvOptions(throttle=True, action_delay=1)
    gen = torch.Generator().manual_seed(1)
    action = 2 * torch.randn(N, 4, generator=gen, dtype=torch.float64)
    action[3, 3], action[4, 3], action[5, 0] = math.nan, math.inf, -math.inf
    lo = torch.tensor([-25 * DEG, -25 * DEG, -30 * DEG], dtype=torch.float64)
    state = {
        "pending_action": torch.rand(N, 3, generator=gen, dtype=torch.float64),
        "throttle": torch.rand(N, 1, generator=gen, dtype=torch.float64),
        "pending_throttle": torch.rand(N, 1, generator=gen, dtype=torch.float64),
    }
    batched = command(opts, action, state, lo, -lo)
    for i in range(N):
        one = command(opts, action[i].numpy(), _row(state, i), lo.numpy(), -lo.numpy(), xp=SCALAR)
        for b, o in zip(batched, one):
            np.testing.assert_array_equal(np.atleast_1d(o), b[i].numpy())
    assert batched[2][3].item() == 0.0 and batched[2][4].item() == 1.0  # NaN is 0, inf full


def test_every_reward_term_on_floats_is_its_part_on_tensors():
    gen = torch.Generator().manual_seed(2)
    stack = reward_transforms(
        "pbrs",
        gamma=0.99,
        action_rate={"weight": 0.01},
        altitude={"weight": 300.0, "scale_ft": 300.0},
        altitude_relative={"weight": 300.0, "scale_ft": 300.0, "measured_to": "entry"},
    )

    def state(extra):
        terms = {k: 0.3 * torch.randn(N, 1, generator=gen, dtype=torch.float64) for k in TERM_NAMES}
        terms["rate_norm"] = terms["rate_norm"].abs()  # about half below the phase threshold
        terms["alpha_err"] = terms["alpha_err"] * 0.1  # some inside the bonus tolerance
        loss = 2_000 * torch.randn(N, 1, generator=gen, dtype=torch.float64)
        entry = loss - 300 * torch.rand(N, 1, generator=gen, dtype=torch.float64)
        losses = {"altitude_loss": loss, "altitude_loss_entry": entry}
        return TensorDict({"reward_terms": terms, **losses, **extra}, [N])

    flags = lambda p: torch.rand(N, 1, generator=gen) < p  # noqa: E731
    td = state({})
    td["next"] = state({"recovered": flags(0.5), "terminated": flags(0.3)})
    for term in stack:
        batched = term.part(td, td["next"])
        for i in range(N):
            row = scalars(td[i : i + 1])
            one = term.reward(SCALAR, Transition(row), Transition(row["next"]))
            assert one == pytest.approx(batched[i].item(), rel=1e-12, abs=1e-12), (term, i)
