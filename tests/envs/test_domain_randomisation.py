"""Observation noise and action delay: off by default, and when on they do what they say."""

from __future__ import annotations

import pytest
import torch

from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.envs.options import OBS_NOISE_STD


def env(**kw):
    return HarvSpinEnv(num_envs=256, reset_mode="upset", seed=0, dtype=torch.float64, **kw)


def test_observation_noise_has_the_documented_std_and_leaves_the_critic_input_clean():
    td = env(obs_noise=2.0).reset()
    clean = torch.cat(
        [td["flight", k] for k in ("V", "alpha", "beta", "p", "q", "r", "mu", "gamma")], -1
    )
    err = td["observation"][:, :8] - clean
    std = torch.tensor(OBS_NOISE_STD, dtype=torch.float64)
    ratio = err.std(0) / (2.0 * std)
    assert ((ratio > 0.8) & (ratio < 1.2)).all(), ratio
    assert torch.equal(td["privileged"][:, :8], clean)
    assert torch.equal(td["observation"][:, 8:], td["target"])
    quiet = env().reset()
    assert torch.equal(
        quiet["observation"][:, :8],
        torch.cat(
            [quiet["flight", k] for k in ("V", "alpha", "beta", "p", "q", "r", "mu", "gamma")], -1
        ),
    )


def test_one_step_action_delay_applies_the_previous_command():
    delayed, direct = env(action_delay=1), env()
    a1 = torch.full((256, 3), 0.1, dtype=torch.float64)
    a2 = torch.full((256, 3), -0.1, dtype=torch.float64)
    td_d, td_n = delayed.reset(), direct.reset()
    start = td_d["surfaces"].clone()
    td_d = delayed.step(td_d.set("action", a1))["next"]
    assert torch.equal(td_d["surfaces"], start)  # the first command waits one period
    td_d = delayed.step(td_d.set("action", a2))["next"]
    assert torch.allclose(td_d["surfaces"], a1)
    td_n = direct.step(td_n.set("action", a1))["next"]
    assert torch.allclose(td_n["surfaces"], a1)


@pytest.mark.parametrize(
    "kw, match", [({"obs_noise": -1.0}, "obs_noise"), ({"action_delay": 2}, "action_delay")]
)
def test_bad_randomisation_options_are_named(kw, match):
    with pytest.raises(ValueError, match=match):
        env(**kw)


def test_a_wrong_action_shape_names_the_expected_shape():
    e = env()
    td = e.reset()
    with pytest.raises(ValueError, match=r"shape \(256, 3\)"):
        e.step(td.set("action", torch.zeros(256, 2, dtype=torch.float64)))
