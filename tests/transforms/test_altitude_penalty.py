"""``AltitudePenalty``: a cost on sink rate before the recovered latch, nothing while climbing
or after the latch, so that a recovery's summed penalty is proportional to the altitude lost."""

from __future__ import annotations

import pytest
import torch

from harv_torchrl.transforms import AltitudePenalty, reward_transforms

from ._transitions import transition


def _with_latch(td, recovered):
    td["next"].set("recovered", torch.tensor(recovered).reshape(-1, 1))
    return td


def test_sink_before_the_latch_costs_weight_per_ft_s_climb_and_after_the_latch_cost_nothing():
    td = _with_latch(transition({"sink_rate": [250.0, -40.0, 250.0]}, batch=3),
                     [False, False, True])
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
