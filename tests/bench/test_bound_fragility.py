"""The bound's fragility bench: its cells by hand, the noisy and the switching controllers, and
one short flight of the shipped seed-spin bound under every condition."""

import pytest
import torch
from tensordict import TensorDict

from harv_torchrl.bench.bound_fragility import (
    NoisyCommands,
    OpenLoopThen,
    cell,
    conditions,
    main,
    measure,
    rate_excess,
)
from harv_torchrl.dynamics import surface_bounds


class _Fixed(torch.nn.Module):
    control_period = 0.1

    def __init__(self, action):
        super().__init__()
        self.a = action

    def forward(self, td):
        td["action"] = self.a.expand(td.batch_size[0], 3).clone()
        return td


def test_a_cell_is_the_median_ratio_over_the_recovered_and_over_all():
    lost = torch.tensor([100.0, 300.0, 50.0, 400.0])
    best = torch.tensor([100.0, 100.0, 100.0, 200.0])  # ratios 1, 3, 0.5, 2
    tv = torch.tensor([5.0, 9.0, 7.0, 1.0])
    c = cell(lost, torch.tensor([True, True, False, True]), best, tv)
    assert (c["recovered"], c["aircraft"]) == (3, 4)
    assert c["total_variation_p50_rad"] == 5.0  # of every aircraft: the lower middle of four
    assert c["x_best_known_p50"] == 2.0  # of 1, 3, 2
    assert c["x_best_known_p50_all"] == 2.0  # of 1, 3, inf, 2: the lower middle of four
    assert c["altitude_lost_p50_ft"] == 300.0  # of 100, 300, 400
    c = cell(lost, torch.tensor([True, False, False, False]), best)
    assert c["x_best_known_p50"] == 1.0 and c["x_best_known_p50_all"] is None  # inf: no JSON
    assert c["total_variation_p50_rad"] is None
    c = cell(lost, torch.zeros(4, dtype=torch.bool), best)
    assert c["x_best_known_p50"] is None and c["altitude_lost_p50_ft"] is None


def test_the_noise_has_its_size_in_half_travel_and_stays_within_travel():
    lo, hi = surface_bounds(dtype=torch.float32)
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    td = TensorDict({"time": torch.zeros(20_000, 1)}, batch_size=(20_000,))
    a = NoisyCommands(_Fixed(mid), 0.1, seed=3, seconds=1.0)(td.clone())["action"]
    z = (a - mid) / half
    assert z.std(0).tolist() == pytest.approx([0.1] * 3, rel=0.03)
    assert z.mean(0).abs().max() < 0.005
    again = NoisyCommands(_Fixed(mid), 0.1, seed=3, seconds=1.0)(td.clone())["action"]
    other = NoisyCommands(_Fixed(mid), 0.1, seed=4, seconds=1.0)(td.clone())["action"]
    assert torch.equal(a, again) and not torch.equal(a, other)
    wide = NoisyCommands(_Fixed(mid), 10.0, seed=3, seconds=1.0)(td.clone())["action"]
    assert bool(((wide >= lo) & (wide <= hi)).all())
    assert bool((wide == hi).any()) and bool((wide == lo).any())  # clipped, not wrapped


def test_the_noise_is_a_function_of_flight_time_shared_by_every_controller():
    """Two controllers with the same seed, one called every 0.05 s and one every 0.1 s, meet
    the same draw in each 0.1-s interval, and a new one in the next."""
    lo, hi = surface_bounds(dtype=torch.float32)
    mid = (lo + hi) / 2

    def noise(ctrl, t):
        td = TensorDict({"time": torch.full((4, 1), t)}, batch_size=(4,))
        return ctrl(td)["action"] - mid

    fast, slow = NoisyCommands(_Fixed(mid), 0.1, seed=5), NoisyCommands(_Fixed(mid), 0.1, seed=5)
    f = [noise(fast, t) for t in (0.0, 0.05, 0.1, 0.15)]  # twice as many calls as the slow one
    s = [noise(slow, t) for t in (0.0, 0.1)]
    assert torch.equal(f[0], s[0]) and torch.equal(f[1], s[0])  # the same interval
    assert torch.equal(f[2], s[1]) and torch.equal(f[3], s[1])
    assert not torch.equal(f[2], f[0])
    assert not torch.equal(f[0][0], f[0][1])  # each aircraft its own
    # late in a flight the float32 clock sits just below the grid: still its own interval
    for k in (82, 399, 900):
        t = float(torch.tensor(k * 0.1, dtype=torch.float32))
        assert t < k * 0.1 or k != 82  # 8.2 s: the float32 clock just below its instant
        want = fast.table[:, k] * 0.1 * (hi - lo).double() / 2
        assert torch.allclose(noise(fast, t).double(), want, atol=1e-6)


def test_the_history_flies_until_each_aircrafts_switch_then_the_other_controller():
    commands = torch.arange(5.0)[None, :, None].expand(2, 5, 3).clone() * 0.01
    after = torch.tensor([0.2, 0.2, 0.2])
    ctrl = OpenLoopThen(commands, 0.1, torch.tensor([0.25, 10.0]), _Fixed(after))

    def at(t):
        td = TensorDict(
            {"time": torch.full((2, 1), t), "plant_state": torch.zeros(2, 13)}, batch_size=(2,)
        )
        return ctrl(td)["action"]

    assert torch.allclose(at(0.1), torch.tensor([[0.01] * 3, [0.01] * 3]))
    # aircraft 0 switched at 0.25 s; aircraft 1 still on its history, knot 3
    assert torch.allclose(at(0.3), torch.tensor([[0.2] * 3, [0.03] * 3]))

    class _Half(_Fixed):
        control_period = 0.05

    # at a 0.05-s controller's period: each knot held over two sub-steps, exactly
    ctrl = OpenLoopThen(commands, 0.1, torch.tensor([10.0, 10.0]), _Half(after))
    assert ctrl.control_period == 0.05
    for t, knot in ((0.0, 0), (0.05, 0), (0.1, 1), (0.15, 1), (0.2, 2), (0.25, 2)):
        assert torch.allclose(at(t), torch.full((2, 3), 0.01 * knot)), t

    class _Odd(_Fixed):
        control_period = 0.03

    with pytest.raises(ValueError, match="period 0.03 s does not divide the knots' 0.1 s"):
        OpenLoopThen(commands, 0.1, torch.tensor([1.0, 1.0]), _Odd(after))


def test_the_histories_rates_are_counted_from_the_start_up_to_the_recovery():
    # one aircraft, 0.1-s knots: stabilator 0 -> 0.1 -> 0.1 -> 0.5 (1, 0, 4 rad/s), the
    # others still; the recovery at 0.15 s, so the steps starting at 0 and 0.1 s count
    commands = torch.tensor([[[0.1, 0, 0], [0.1, 0, 0], [0.5, 0, 0]]])
    r = rate_excess(
        commands, torch.zeros(1, 3), 0.1, torch.tensor([0.15]), torch.tensor([0.5, 1, 1])
    )
    assert r["steps_over_limit"] == pytest.approx([0.5, 0, 0])  # 1 rad/s of the two counted
    assert r["aircraft_over_limit"] == [1.0, 0.0, 0.0]
    assert r["fastest_p50_rad_s"] == pytest.approx([1.0, 0, 0])  # the 4 rad/s step is after
    # a recovery on the knot itself (the env's float32 clock): the step starting there is after
    on_knot = torch.tensor([0.2], dtype=torch.float32)
    r = rate_excess(commands, torch.zeros(1, 3), 0.1, on_knot, torch.tensor([0.5, 1, 1]))
    assert r["fastest_p50_rad_s"] == pytest.approx([1.0, 0, 0])


def test_the_conditions_change_one_thing_each():
    c = conditions([0.05], [0.1])
    assert list(c) == ["nominal", "spread 0.05", "rate-limited", "delay", "noise 0.1"]
    assert list(conditions([], [0.1], fixed=False)) == ["nominal", "noise 0.1"]
    assert c["nominal"] == {"env": {}, "noise": 0.0}
    assert c["spread 0.05"]["env"] == {
        "param_spread": {"coef": 0.05, "mass": 0.05, "inertia": 0.05}
    }
    assert c["rate-limited"]["env"] == {"actuator": "rate_limited"}
    assert c["delay"]["env"] == {"action_delay": 1}
    assert c["noise 0.1"] == {"env": {}, "noise": 0.1}


def test_the_seed_spins_bound_replays_and_an_airframe_change_moves_it():
    """The shipped seed-spin bound, 14 s (it recovers at 10.2 s nominally, the latch 2 s
    later): its own altitude on the nominal plant, and another on an airframe 20 % off."""
    out = measure(
        [], "seed", 1, 2, 14.0, [0.2], [0.1], draw_seed=0, fixed=False, log=lambda s: None
    )
    assert out["aircraft_flown"] == [0]
    assert list(out["rows"]) == ["nominal", "spread 0.2", "noise 0.1"]
    nominal = out["rows"]["nominal"]
    assert list(nominal) == ["best known", "best known, then SMC"]  # no other controller
    assert nominal["best known"]["recovered"] == 1
    assert nominal["best known"]["x_best_known_p50"] == pytest.approx(1.0, abs=0.01)
    held = nominal["best known, then SMC"]  # the SMC takes over at 10.2 s, when it began
    assert held["recovered"] == 1 and held["x_best_known_p50"] == pytest.approx(1.0, abs=0.01)
    for cond in ("spread 0.2", "noise 0.1"):
        moved = out["rows"][cond]["best known"]
        assert moved["recovered"] == 0 or moved["x_best_known_p50"] != pytest.approx(1.0, abs=0.01)
    # the same commands on another airframe; noise on them moves the surfaces more
    tv = {c: out["rows"][c]["best known"]["total_variation_p50_rad"] for c in out["rows"]}
    assert tv["spread 0.2"] == pytest.approx(tv["nominal"], rel=0.05)
    assert tv["noise 0.1"] > 1.5 * tv["nominal"]
    r = out["history_rates"]  # the seed spin's history moves the surfaces faster than allowed
    assert max(r["aircraft_over_limit"]) == 1.0 and max(r["fastest_p50_rad_s"]) > 1.0


def test_bad_arguments_name_the_value(capsys):
    with pytest.raises(SystemExit):
        main(["--spreads", "0.02,1.5"])
    assert "--spreads '0.02,1.5': each value must be in [0, 1)" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--noise", "0.1,0.1"])
    assert "--noise '0.1,0.1': a value is repeated" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--seconds", "0"])
    assert "--seconds finite and > 0, got" in capsys.readouterr().err
