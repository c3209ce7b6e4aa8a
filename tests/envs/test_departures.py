"""The departure generator: states flown into by the plant, finite, inside the data, post-stall,
reproducible per seed and cached on disk; and the env's departure, mixed and states resets."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from harv_torchrl.dynamics import DEG, flight_outputs
from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.envs import departures as D
from harv_torchrl.envs.terms import Envelope

#: A small, fast distribution: short holds, few rows.
SMALL = dataclasses.replace(D.DepartureDistribution(), hold=(1.5, 3.0))
SIZE = 24


@pytest.fixture(scope="module")
def bank(tmp_path_factory):
    import os

    old = os.environ.get("HARV_CACHE_DIR")
    os.environ["HARV_CACHE_DIR"] = str(tmp_path_factory.mktemp("cache"))
    D._bank_cpu.cache_clear()
    try:
        yield D.departure_bank(SIZE, SMALL, seed=3, dtype=torch.float64)
    finally:
        if old is None:
            os.environ.pop("HARV_CACHE_DIR")
        else:
            os.environ["HARV_CACHE_DIR"] = old


def test_departures_are_finite_inside_the_data_post_stall_and_high_enough(bank):
    x, u = bank
    assert x.shape == (SIZE, 13) and u.shape == (SIZE, 4)
    assert torch.isfinite(x).all() and torch.isfinite(u).all()
    y = flight_outputs(x)
    env = Envelope()
    assert ((y[:, 1] >= env.alpha_min) & (y[:, 1] <= env.alpha_max)).all()
    assert ((y[:, 0] >= env.v_min) & (y[:, 0] <= env.v_max)).all()
    post_stall = (y[:, 1] >= SMALL.post_stall_alpha_deg * DEG) | (
        x[:, 3:6].norm(dim=-1) >= SMALL.post_stall_rate
    )
    assert post_stall.all()
    assert (y[:, 12] >= SMALL.min_handover_altitude).all()
    # The held inputs are the distribution's: aft stick, surfaces within their ranges.
    assert (
        (u[:, 0] >= SMALL.de_deg[0] * DEG - 1e-12) & (u[:, 0] <= SMALL.de_deg[1] * DEG + 1e-12)
    ).all()
    # They are departures, not the entry condition: every state has left wings-level flight.
    assert (y[:, 1] > SMALL.alpha_deg[1] * DEG).float().mean() > 0.9


def test_same_seed_same_bank_other_seed_other_bank_and_the_disk_cache_is_used(
    bank, tmp_path, monkeypatch
):
    monkeypatch.setenv("HARV_CACHE_DIR", str(tmp_path))
    D._bank_cpu.cache_clear()
    again = D.departure_bank(SIZE, SMALL, seed=3, dtype=torch.float64)
    assert torch.equal(again[0], bank[0])
    files = list(tmp_path.glob("departure_bank_*.pt"))
    assert len(files) == 1
    # A cached file is read instead of integrating again: plant_step is not called.
    D._bank_cpu.cache_clear()
    monkeypatch.setattr(D, "plant_step", lambda *a, **k: (_ for _ in ()).throw(AssertionError))
    cached = D.departure_bank(SIZE, SMALL, seed=3, dtype=torch.float64)
    assert torch.equal(cached[0], bank[0])
    # A corrupt cache file is recomputed, not trusted.
    monkeypatch.undo()
    monkeypatch.setenv("HARV_CACHE_DIR", str(tmp_path))
    files[0].write_bytes(b"garbage")
    D._bank_cpu.cache_clear()
    assert torch.equal(D.departure_bank(SIZE, SMALL, seed=3, dtype=torch.float64)[0], bank[0])
    other = D.departure_bank(SIZE, SMALL, seed=4, dtype=torch.float64)[0]
    assert not torch.allclose(other, bank[0])


def test_a_distribution_that_keeps_nothing_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setenv("HARV_CACHE_DIR", "off")
    hopeless = dataclasses.replace(
        SMALL, hold=(0.1, 0.1), post_stall_alpha_deg=89.0, post_stall_rate=50.0
    )
    with pytest.raises(ValueError, match="accepted 0 of"):
        D.departure_bank(2, hopeless, seed=0)


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"V": (300.0, 200.0)}, "V=.*low <= high"),
        ({"hold": (0.0, 1.0)}, "hold"),
        ({"V": (10.0, 200.0)}, ">= 60 ft/s"),
        ({"speed": (1, 2)}, "speed"),
    ],
)
def test_bad_departure_ranges_name_the_field(bad, match):
    with pytest.raises(ValueError, match=match):
        D.DepartureDistribution.from_config(bad)


def test_departure_and_mixed_resets_draw_from_their_sources(bank, monkeypatch, tmp_path):
    monkeypatch.setenv("HARV_CACHE_DIR", str(tmp_path))
    kw = dict(
        departures=SMALL,
        departure_bank_size=SIZE,
        departure_seed=3,
        bank_size=2,
        dtype=torch.float64,
    )
    dep = HarvSpinEnv(num_envs=16, reset_mode="departure", seed=0, **kw).reset()
    # every departure reset is a bank row, with the held input as its starting surfaces
    dist = torch.cdist(dep["plant_state"], bank[0])
    assert (dist.min(-1).values < 1e-9).all()
    rows = dist.argmin(-1)
    assert torch.allclose(dep["surfaces"], bank[1][rows, :3])
    mixed = HarvSpinEnv(
        num_envs=64,
        reset_mode="mixed",
        seed=0,
        mixture={"spin": 1.0, "departure": 1.0, "upset": 0.0},
        **kw,
    ).reset()
    from_bank = torch.cdist(mixed["plant_state"], bank[0]).min(-1).values < 1e-9
    assert 0 < int(from_bank.sum()) < 64  # both sources drawn, no box upset
    with pytest.raises(ValueError, match="mixture keys"):
        HarvSpinEnv(num_envs=2, reset_mode="mixed", mixture={"spinn": 1.0}, **kw)
    with pytest.raises(ValueError, match="positive sum"):
        HarvSpinEnv(num_envs=2, reset_mode="mixed", mixture={"spin": 0.0}, **kw)


def test_states_mode_flies_row_i_as_aircraft_i_and_checks_the_shape(bank):
    x = bank[0][:5]
    env = HarvSpinEnv(num_envs=5, reset_mode="states", initial_states=x, dtype=torch.float64)
    assert torch.equal(env.reset()["plant_state"], x)
    assert torch.equal(env.reset()["plant_state"], x)  # every reset: the same rows
    with pytest.raises(ValueError, match=r"initial_states of shape \(4, 13\)"):
        HarvSpinEnv(num_envs=4, reset_mode="states", initial_states=x)


def test_the_altitude_penalty_to_the_entry_sums_to_the_latchs_altitude_lost(bank):
    """Flown by the SMC from four departures: ``measured_to="entry"`` sums, per recovery, to
    ``-w log(1 + altitude lost / c)`` with the latch's (the benchmark's) altitude lost; the
    default ``"latch"`` to the same of the altitude lost up to the latch, 2 s later."""
    from torchrl.envs import TransformedEnv

    from harv_torchrl.controllers import make_controller
    from harv_torchrl.transforms import reward_transforms

    x, u = bank
    w, c = 300.0, 300.0
    base = HarvSpinEnv(
        num_envs=4,
        reset_mode="states",
        initial_states=x[:4],
        initial_surfaces=u[:4, :3],
        control_period=0.1,
        max_seconds=20.0,
        dtype=torch.float64,
        seed=0,
    )
    stack = reward_transforms(
        "pbrs",
        altitude={"weight": w, "scale_ft": c, "measured_to": "entry"},
        altitude_relative={"weight": w, "scale_ft": c},
    )
    td = TransformedEnv(base, stack).rollout(
        120, policy=make_controller("smc"), break_when_any_done=False
    )
    nxt = td["next"]
    assert not nxt["done"].any()  # one flight each, no reset
    recovered = nxt["recovered"][:, -1, 0]
    assert recovered.sum() >= 3
    parts = nxt["reward_parts"]
    entry = parts["altitude"].sum((1, 2))
    latch = parts["altitude_relative"].sum((1, 2))
    last = nxt["recovered"][..., 0].float().argmax(1) - 1  # the step before the latch
    cost = lambda ft: -w * torch.log1p(ft.clamp_min(0) / c).item()  # noqa: E731 (a climb is 0)
    sinking = 0
    for i in recovered.nonzero().flatten().tolist():
        lost = nxt["altitude_lost"][i, -1, 0]
        at_latch = nxt["altitude_loss"][i, last[i], 0]  # the latched step itself is free
        assert entry[i] == pytest.approx(cost(lost), rel=1e-9, abs=1e-9)
        assert latch[i] == pytest.approx(cost(at_latch), rel=1e-9, abs=1e-9)
        if lost > 0:
            sinking += 1
            assert at_latch > lost + 50  # the 2-s hold loses altitude too
    assert sinking >= 2
