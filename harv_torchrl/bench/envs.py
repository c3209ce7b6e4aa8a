"""Environment throughput cells: the batched ``HarvSpinEnv``, its Gymnasium twin, and the NumPy
single-aircraft baseline (:mod:`harv_torchrl.bench.numpy_harv`).

Both fly the training task (``conf/env/spin.yaml``: spin handovers with noise, 60 s episodes,
the ``pbrs`` reward transforms) at the same control period, with uniformly random actions, and
reset finished episodes as they go (``step_and_maybe_reset``, what TorchRL's Collector calls; the
twin resets when ``terminated or truncated``). Rates are aircraft control steps per second:
``N * env steps/s`` (each control step integrates ``control_period / 0.01`` RK4 steps). An env
cell also times the plant alone at its N (the same substeps through the env's own plant step),
so the report shows what share of the plant-only rate the whole env step keeps.
"""

from __future__ import annotations

import time

import torch

from .common import emit, peak_cuda_mb, peak_rss_mb, rate

TASK = dict(reset_mode="spin", max_seconds=60.0, handover_noise=0.5, bank_size=64)


def env_cell(spec: dict) -> None:
    from torchrl.envs import TransformedEnv

    from ..envs import HarvSpinEnv
    from ..transforms import reward_transforms

    torch.set_num_threads(spec["threads"])
    dev = spec["device"]
    sync = torch.cuda.synchronize if dev.startswith("cuda") else (lambda: None)
    base = HarvSpinEnv(
        num_envs=spec["n"],
        control_period=spec["control_period"],
        compile_plant=spec["compiled"],
        stagger_start=True,
        seed=0,
        device=dev,
        validate_actions=False,
        **TASK,
    )
    env = TransformedEnv(base, reward_transforms("pbrs", gamma=spec["gamma"]))
    td = env.reset()
    state = {"td": td}

    def step():
        td = state["td"].set("action", env.action_spec.rand())
        _, state["td"] = env.step_and_maybe_reset(td)

    with torch.no_grad():
        t0 = time.perf_counter()
        step()  # the first step compiles the plant when asked
        sync()
        first_s = time.perf_counter() - t0
        calls = rate(step, spec["seconds"], sync)
        # The plant alone at the same N: the control period's RK4 substeps through the env's
        # own (compiled) plant step, nothing else.
        td = state["td"]
        x, params = td["plant_state"], base.plant_params(td["params"])
        u = torch.cat((td["surfaces"], td["params", "thrust"].unsqueeze(-1)), -1)

        def plant():
            y = x
            for _ in range(base.substeps):
                y = base.step_plant(y, u, params)

        plant_calls = rate(plant, spec["seconds"], sync)
    emit(
        dict(
            kind="env",
            n=spec["n"],
            mode="compile" if spec["compiled"] else "eager",
            steps_per_s=spec["n"] * calls,
            plant_steps_per_s=spec["n"] * plant_calls,
            step_ms=1e3 / calls,
            first_step_s=first_s,
            peak_rss_mb=peak_rss_mb(),
            peak_cuda_mb=peak_cuda_mb(dev),
        )
    )


def gym_cell(spec: dict) -> None:
    import gymnasium as gym

    import harv_torchrl  # noqa: F401  (registers the env id)

    from ..envs.gym_env import ENV_ID

    env = gym.make(
        ENV_ID,
        control_period=spec["control_period"],
        gamma=spec["gamma"],
        threads=spec["threads"],
        **TASK,
    )
    _emit_single(env, spec, kind="gym", mode="gym twin")


def _emit_single(env, spec: dict, *, kind: str, mode: str) -> None:
    """Rate of one Gymnasium env stepped with random actions, reset when an episode ends."""
    env.action_space.seed(0)
    env.reset(seed=0)

    def step():
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()

    calls = rate(step, spec["seconds"])
    emit(
        dict(
            kind=kind,
            n=1,
            mode=mode,
            steps_per_s=calls,
            step_ms=1e3 / calls,
            first_step_s=None,
            peak_rss_mb=peak_rss_mb(),
            peak_cuda_mb=None,
        )
    )


def numpy_task_env(control_period: float):
    """:class:`~harv_torchrl.bench.numpy_harv.NumpyHarvGymEnv` on the twin's task: the same 64
    handover states (the spin bank, noise 0.5) and episode length."""
    from ..bench.numpy_harv import NumpyHarvGymEnv
    from ..envs import HarvSpinEnv

    bank = HarvSpinEnv(num_envs=64, seed=0, **TASK).reset()["plant_state"]
    return NumpyHarvGymEnv(
        bank.double().numpy(), control_period=control_period, max_seconds=TASK["max_seconds"]
    )


def numpy_cell(spec: dict) -> None:
    """The NumPy baseline env on the twin's task (:func:`numpy_task_env`), random actions."""
    torch.set_num_threads(spec["threads"])
    _emit_single(numpy_task_env(spec["control_period"]), spec, kind="numpy", mode="NumPy baseline")
