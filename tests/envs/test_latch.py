"""The env's online recovery latch and the benchmark's offline recovery index agree on every
sequence of recovered conditions (the same first sample, the same altitude)."""

from __future__ import annotations

import torch

from harv_torchrl.envs.latch import LATCH_KEYS, initial_latch, update_latch
from harv_torchrl.evaluation.metrics import recovery_index


def _fly_latch(cond: torch.Tensor, h: torch.Tensor, period: float, hold: int) -> dict:
    n, steps = cond.shape
    latch = initial_latch(h[:, :1])
    for k in range(steps):
        t = torch.full((n, 1), k * period)
        latch = update_latch(
            latch,
            cond[:, k : k + 1],
            t,
            h[:, k : k + 1],
            h[:, :1],
            period=period,
            hold_periods=hold,
        )
    return latch


def test_online_latch_matches_the_offline_recovery_index():
    gen = torch.Generator().manual_seed(0)
    n, steps, period, hold = 512, 120, 0.1, 20
    # runs of the condition of random lengths: some hold long enough, some never do
    p_on = torch.rand(n, 1, generator=gen) * 0.2 + 0.8
    cond = torch.rand(n, steps, generator=gen) < p_on
    h = 20_000.0 - torch.cumsum(torch.rand(n, steps, generator=gen) * 30.0, 1)
    latch = _fly_latch(cond, h, period, hold)
    k = recovery_index(cond, hold)
    rec = k >= 0
    assert 0.2 < rec.float().mean() < 0.9  # both outcomes are exercised
    assert torch.equal(latch["recovered"].squeeze(1), rec)
    t_off = k[rec].double() * period
    torch.testing.assert_close(
        latch["time_to_recover"].squeeze(1)[rec].double(), t_off, rtol=0, atol=1e-4
    )
    lost = h[:, 0] - h.gather(1, k.clamp_min(0)[:, None]).squeeze(1)
    torch.testing.assert_close(latch["altitude_lost"].squeeze(1)[rec], lost[rec])
    assert (latch["time_to_recover"][~rec] == -1).all()
    assert (latch["altitude_lost"][~rec] == -1).all()
    assert set(latch) == set(LATCH_KEYS)


def test_the_latch_holds_once_set():
    cond = torch.ones(1, 40, dtype=torch.bool)
    cond[0, 25:] = False  # the condition is lost after recovering
    h = torch.linspace(10_000.0, 9_000.0, 40)[None]
    latch = _fly_latch(cond, h, 0.1, 20)
    assert bool(latch["recovered"]) and float(latch["time_to_recover"]) == 0.0
    assert float(latch["cond_time"]) == -1.0  # outside the condition now, latch unchanged
