"""A new reward term is one transform class and one config entry: no Python dispatch to edit.

The toy term below is added to the default run's reward by a Hydra override, built by
``reward_stack`` from its ``_target_`` and stepped in the real env next to the default terms."""

from __future__ import annotations

import pytest
import torch
from hydra import compose, initialize_config_dir

from harv_torchrl import CONF_DIR
from harv_torchrl.checks import ConfigError
from harv_torchrl.training.builders import make_env
from harv_torchrl.transforms import RewardTerm


class HighRateBonus(RewardTerm):
    """Toy term: ``value`` on every step whose body-rate norm exceeds ``above`` rad/s."""

    part_name = "high_rate_bonus"

    def __init__(self, value: float = 1.0, above: float = 0.5) -> None:
        super().__init__([("reward_terms", "rate_norm")])
        self.value, self.above = float(value), float(above)

    def part(self, tensordict, next_tensordict):
        rate = next_tensordict.get(("reward_terms", "rate_norm"))
        return self.value * (rate > self.above).to(rate.dtype)


def _env(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=["env=spin", "env.num_envs=8", "env.compile_plant=false", *overrides],
        )
    return make_env(cfg.env, cfg.reward, gamma=cfg.algo.gamma, seed=0, normalize=False)


def _one_step(env):
    td = env.reset()
    td["action"] = torch.zeros(8, 3)
    return env.step(td)["next"]


def test_a_new_term_from_one_yaml_entry_adds_to_the_reward():
    target = f"{__name__}.HighRateBonus"
    plain = _one_step(_env())
    added = _one_step(_env(f"+reward.bonus={{_target_:{target},value:2.5,above:0.5}}"))
    spinning = plain["reward_terms", "rate_norm"] > 0.5
    assert spinning.any()  # the seed spin still turns at handover
    bonus = added["reward_parts", "high_rate_bonus"]
    torch.testing.assert_close(bonus, 2.5 * spinning.float())
    torch.testing.assert_close(added["reward"], plain["reward"] + bonus)
    # the default terms are all still there, in their order, before the new one
    names = [type(t).__name__ for t in _env(f"+reward.bonus={{_target_:{target}}}").transform[0]]
    assert names == [
        "TwoPhaseReward",
        "PotentialShaping",
        "ActionRatePenalty",
        "AltitudePenalty",
        "HighRateBonus",
    ]


def test_an_entry_without_a_target_or_with_a_bad_one_is_named():
    with pytest.raises(ConfigError, match=r"reward.extra needs a _target_"):
        _env("+reward.extra={weight:1.0}")
    with pytest.raises(ConfigError, match=r"reward.action_rate: .*weight must be >= 0"):
        _env("reward.action_rate.weight=-1")
