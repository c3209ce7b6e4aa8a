"""``AltitudePenalty``: a cost on sink rate before the recovered latch, nothing while climbing
or after the latch, so that a recovery's summed penalty is proportional to the altitude lost."""

from __future__ import annotations

import math

import pytest
import torch

from harv_torchrl.transforms import AltitudePenalty, reward_transforms

from ._transitions import transition


def _with_latch(td, recovered):
    td["next"].set("recovered", torch.tensor(recovered).reshape(-1, 1))
    return td


def test_sink_before_the_latch_costs_weight_per_ft_s_climb_and_after_the_latch_cost_nothing():
    td = _with_latch(
        transition({"sink_rate": [250.0, -40.0, 250.0]}, batch=3), [False, False, True]
    )
    AltitudePenalty(weight=0.01)(td)
    part = td["next", "reward_parts", "altitude"].squeeze(-1)
    assert torch.allclose(part, torch.tensor([-2.5, 0.0, 0.0]))
    assert torch.allclose(td["next", "reward"].squeeze(-1), part)  # added to the env's 0


def test_until_recovered_false_charges_the_glide_too():
    td = _with_latch(transition({"sink_rate": 100.0}), [True])
    AltitudePenalty(weight=0.01, until_recovered=False)(td)
    assert td["next", "reward"].item() == pytest.approx(-1.0)


def test_summed_over_a_descent_it_is_the_altitude_lost_times_weight_over_the_period():
    # 30 control periods of 0.1 s sinking at 200 ft/s lose 600 ft
    period, sink, steps, w = 0.1, 200.0, 30, 0.005
    total = 0.0
    for _ in range(steps):
        td = _with_latch(transition({"sink_rate": sink}), [False])
        AltitudePenalty(weight=w)(td)
        total += td["next", "reward"].item()
    assert total == pytest.approx(-w * (sink * period * steps) / period)


def test_the_named_stacks_include_it_only_when_configured():
    names = [type(t).__name__ for t in reward_transforms("pbrs", altitude={"weight": 0.01})]
    assert names[-1] == "AltitudePenalty"
    assert "AltitudePenalty" not in [type(t).__name__ for t in reward_transforms("pbrs")]
    with pytest.raises(ValueError, match="altitude weight must be >= 0, got -1"):
        AltitudePenalty(weight=-1)


def _loss_step(before_ft, after_ft, recovered=False):
    td = _with_latch(transition({}, batch=len(before_ft)), [recovered] * len(before_ft))
    td.set("altitude_loss", torch.tensor(before_ft).reshape(-1, 1))
    td["next"].set("altitude_loss", torch.tensor(after_ft).reshape(-1, 1))
    return td


def test_relative_cost_telescopes_to_the_log_of_the_altitude_lost():
    """scale_ft = c: a recovery losing L ft in any number of steps costs w log(1 + L / c), so
    at c = 300 ft, 4,000 -> 4,400 ft (+10 %) costs 1.38 times 600 -> 660 ft (+10 %), where the
    linear cost charges the spin 400 / 60 = 6.7 times more."""
    w, c = 300.0, 300.0
    path = [0.0, 120.0, 80.0, 350.0, 600.0]  # a climb on the way costs back what it gained
    total = 0.0
    for a, b in zip(path[:-1], path[1:]):
        td = _loss_step([a], [b])
        AltitudePenalty(weight=w, scale_ft=c)(td)
        total += td["next", "reward"].item()
    assert total == pytest.approx(-w * torch.log1p(torch.tensor(600.0 / c)).item(), rel=1e-6)
    td = _loss_step([600.0, 4000.0], [660.0, 4400.0])
    AltitudePenalty(weight=w, scale_ft=c)(td)
    dep, spin = td["next", "reward"].squeeze(-1).tolist()
    assert spin / dep == pytest.approx(math.log(4700 / 4300) / math.log(960 / 900), rel=1e-5)
    assert spin / dep == pytest.approx(1.38, abs=0.01)
    # before handover (negative loss: above the handover altitude) counts as 0, after the
    # latch nothing counts
    td = _loss_step([-50.0], [-10.0])
    AltitudePenalty(weight=w, scale_ft=c)(td)
    assert td["next", "reward"].item() == 0.0
    td = _loss_step([600.0], [700.0], recovered=True)
    AltitudePenalty(weight=w, scale_ft=c)(td)
    assert td["next", "reward"].item() == 0.0
    with pytest.raises(ValueError, match="scale_ft must be > 0"):
        AltitudePenalty(weight=w, scale_ft=0.0)


def test_a_relative_cost_stacks_beside_the_linear_one():
    stack = reward_transforms(
        "pbrs", altitude={"weight": 0.02}, altitude_relative={"weight": 300.0, "scale_ft": 300.0}
    )
    names = [t.part_name for t in stack if isinstance(t, AltitudePenalty)]
    assert names == ["altitude", "altitude_relative"]
    td = _loss_step([100.0], [400.0])
    td["next", "reward_terms"].set("sink_rate", torch.tensor([[30.0]]))
    for t in stack:
        if isinstance(t, AltitudePenalty):
            t(td)
    parts = td["next", "reward_parts"]
    assert parts["altitude"].item() == pytest.approx(-0.6)
    expected = -300.0 * math.log((1 + 400 / 300) / (1 + 100 / 300))
    assert parts["altitude_relative"].item() == pytest.approx(expected)
    with pytest.raises(ValueError, match="altitude_relative needs scale_ft"):
        reward_transforms("pbrs", altitude_relative={"weight": 1.0})


def test_measured_to_the_entry_reads_the_entry_loss_and_refuses_what_it_cannot_do():
    td = _loss_step([100.0], [400.0])
    td.set("altitude_loss_entry", torch.tensor([[100.0]]))
    td["next"].set("altitude_loss_entry", torch.tensor([[100.0]]))  # inside the condition
    AltitudePenalty(weight=300.0, scale_ft=300.0, measured_to="entry")(td)
    assert td["next", "reward"].item() == 0.0  # the loss since the entry is not charged
    td = _loss_step([100.0], [400.0])
    AltitudePenalty(weight=300.0, scale_ft=300.0)(td)  # "latch": to now
    assert td["next", "reward"].item() == pytest.approx(-300.0 * math.log(700 / 400))
    with pytest.raises(
        ValueError, match=r"measured_to='ground' is not one of \('latch', 'entry'\)"
    ):
        AltitudePenalty(scale_ft=300.0, measured_to="ground")
    with pytest.raises(ValueError, match="measured_to='entry' needs scale_ft"):
        AltitudePenalty(measured_to="entry")
    assert AltitudePenalty(scale_ft=300.0, measured_to=None).measured_to == "latch"  # yaml null
