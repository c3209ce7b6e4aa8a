"""``device=cuda``: the plant, the env, a tiny training run and a flight on the GPU agree with
the CPU. Skipped where CUDA is not available (the default CI machine); on a GPU machine run
``python -m pytest -q -n 0 tests/gpu`` (and ``python scripts/gpu_check.py`` for the end-to-end
timings at large N)."""

from __future__ import annotations

import pytest
import torch
from hydra import compose, initialize_config_dir

from harv_torchrl import CONF_DIR
from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.evaluation.scenarios import scenario_states
from harv_torchrl.evaluation.simulate import simulate
from harv_torchrl.training.trainer import Trainer

pytestmark = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")

TINY = [
    "env.num_envs=64",
    "env.bank_size=2",
    "env.departure_bank_size=16",
    "env.compile_plant=false",
    "algo.frames_per_batch=256",
    "algo.minibatch_size=128",
    "algo.total_frames=512",
    "algo.epochs=2",
    "algo.teacher.iterations=1",
    "algo.teacher.steps=4",
    "algo.critic_warmup_iters=1",
    "eval.seconds=2",
    "eval.every=1",
    "eval.validation.n=4",
    "eval.validation.spins=1",
    "eval.validation.seconds=2",
    "logger=none",
    "progress=false",
    "threads=1",
]


def _rollout(device: str, dtype=torch.float64, steps: int = 20):
    env = HarvSpinEnv(num_envs=256, reset_mode="upset", seed=3, device=device, dtype=dtype)
    td = env.reset()
    g = torch.Generator().manual_seed(5)
    for _ in range(steps):
        a = (torch.rand(256, 3, generator=g, dtype=dtype) * 2 - 1) * 0.3
        td = env.step(td.set("action", a.to(device)))["next"]
    return td


def test_the_env_on_cuda_matches_the_cpu_in_float64():
    cpu, gpu = _rollout("cpu"), _rollout("cuda")
    assert gpu["observation"].device.type == "cuda"
    torch.testing.assert_close(gpu["plant_state"].cpu(), cpu["plant_state"], rtol=1e-7, atol=1e-6)
    assert torch.equal(gpu["done"].cpu(), cpu["done"])


def test_a_tiny_training_run_on_cuda_ends_with_finite_metrics(tmp_path):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[*TINY, "device=cuda"])
    trainer = Trainer(cfg, tmp_path)
    metrics = trainer.fit()
    assert trainer.frames == 512
    assert next(trainer.actor.parameters()).device.type == "cuda"
    assert all(torch.isfinite(torch.tensor(s["losses/value"])) for s in trainer.history)
    assert metrics["recovered"] in (True, False)
    assert (tmp_path / "policy.pt").is_file()


def test_a_batched_flight_on_cuda_matches_the_cpu():
    """Eight held-out departures flown by PARE for 5 s (float32) on each device."""
    from harv_torchrl.controllers import make_controller

    states, surfaces = scenario_states("departures", 8, seed=2)
    recs = {}
    for device in ("cpu", "cuda"):
        env = HarvSpinEnv(
            num_envs=8,
            reset_mode="states",
            initial_states=states.to(device),
            initial_surfaces=surfaces.to(device),
            target_alpha=0.3,
            max_seconds=5.0,
            device=device,
        )
        recs[device] = simulate(env, make_controller("pare"), fast=False)
    assert recs["cuda"].outputs.device.type == "cuda"
    torch.testing.assert_close(
        recs["cuda"].outputs.cpu(), recs["cpu"].outputs, rtol=1e-3, atol=1e-2
    )
