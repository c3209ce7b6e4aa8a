"""Contracts of the observation normalisation: statistics saved with ``norm_state`` and restored
with ``load_norm_state`` (through a checkpoint file) normalise a fresh env's observations exactly
as the original did, and saving or loading shares no tensors with the live transform."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs import Compose, TransformedEnv

from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.transforms import (
    load_norm_state,
    norm_state,
    observation_norm,
    reward_transforms,
)

pytestmark = pytest.mark.filterwarnings("ignore:Support of VecNormV2")


def normalised_env(seed: int) -> TransformedEnv:
    base = HarvSpinEnv(num_envs=2, reset_mode="upset", target_alpha=None, seed=seed)
    return TransformedEnv(base, Compose(reward_transforms("pbrs"), observation_norm()))


def stats(env: TransformedEnv) -> dict[str, torch.Tensor]:
    return env.transform[-1].state_dict()["_extra_state"]


def test_restored_statistics_reproduce_the_normalised_observation(tmp_path):
    trained = normalised_env(0)
    trained.rollout(8, break_when_any_done=False)  # 2 x 9 observations of statistics
    path = tmp_path / "norm.pt"
    torch.save(norm_state(trained.transform[-1]), path)

    fresh = normalised_env(5)
    load_norm_state(fresh.transform[-1], torch.load(path, weights_only=True))
    untouched = normalised_env(5)
    for env in (trained, fresh, untouched):
        env.set_seed(11)  # the same raw reset observation for all three
    raw = HarvSpinEnv(num_envs=2, reset_mode="upset", target_alpha=None, seed=11).reset()
    obs = {
        name: env.reset()["observation"]
        for name, env in (("trained", trained), ("fresh", fresh), ("untouched", untouched))
    }

    torch.testing.assert_close(obs["fresh"], obs["trained"], rtol=0, atol=0)
    assert not torch.allclose(obs["untouched"], obs["trained"])  # the statistics matter
    assert not torch.allclose(obs["trained"], raw["observation"])  # and they normalise
    assert (obs["trained"][:, :8].abs() < 10).all()


def test_saved_and_loaded_statistics_are_copies():
    trained = normalised_env(0)
    trained.rollout(3, break_when_any_done=False)
    saved = norm_state(trained.transform[-1])
    snapshot = {k: v.clone() for k, v in saved["_extra_state"].items()}

    fresh = normalised_env(1)
    load_norm_state(fresh.transform[-1], saved)
    for env in (trained, fresh):
        env.rollout(3, break_when_any_done=False)  # VecNormV2 updates its statistics in place

    for key, value in snapshot.items():
        assert torch.equal(saved["_extra_state"][key], value), key
    count = "count.-|-.observation"
    assert stats(trained)[count] > snapshot[count] and stats(fresh)[count] > snapshot[count]
