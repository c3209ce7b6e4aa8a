"""End-to-end PPO cells: ``train.py``'s pipeline against Stable-Baselines3 PPO on the Gym twin.

Ours: the :class:`~harv_torchrl.training.Trainer` on the composed default configuration
(``conf/``: N = 1024 aircraft, 32,768 frames per batch, 5 epochs of 8 minibatches, 256x128 Tanh),
with logging off. SB3: ``PPO("MlpPolicy")`` on one ``harv_torchrl/HarvSpin-v0`` env
(:func:`sb3_twin`: the composed ``cfg.env`` and ``cfg.reward``) with the same network, control
period, reward, discount, GAE lambda, clip, learning rate, entropy and critic
coefficients, epochs and minibatches per batch (2,048 steps per rollout in 8 minibatches of 256),
and ``VecNormalize`` observations (ours normalise with ``VecNormV2``).

``fps`` cells train a fixed number of batches. ``first`` cells train until the deterministic
seed-spin evaluation (the trainer's own, :func:`~harv_torchrl.evaluation.scenarios.seed_env`)
first recovers; the parent process enforces the wall-clock budget.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import torch

from .common import emit, peak_cuda_mb, peak_rss_mb


def conf_dir() -> Path:
    """The package's Hydra configuration (:data:`harv_torchrl.CONF_DIR`)."""
    from .. import CONF_DIR

    return CONF_DIR


#: The benchmark's task, whatever train.py's default: pure PPO on the seed spin (the task of the
#: performance tables, docs/performance.md; the generalist's default adds a teacher warm start
#: and a validation that would blur the frames-per-second figures; its reward is the one of the
#: tables' time: the linear altitude cost, no action-rate term, phase 2's tracking from the
#: phase switch on). ``overrides`` come after it.
BENCH_TASK: tuple[str, ...] = (
    "env=spin",
    "algo=ppo",
    "eval.validation.n=0",
    "reward.altitude.scale_ft=null",
    "reward.altitude.weight=0.02",
    "reward.action_rate=null",
    "reward.two_phase.tracking_after_recovery=false",
)


def compose(overrides: list[str]):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        return hydra_compose(config_name="config", overrides=[*BENCH_TASK, *overrides])


def ours_cell(spec: dict) -> None:
    from ..training.trainer import Trainer

    t_start = time.perf_counter()
    first = spec["mode"] == "first"
    common = [
        "logger=none",
        "progress=false",
        f"threads={spec['threads']}",
        f"device={spec['device']}",
        "checkpoint.every=1000000",
    ]
    if first:
        common += [f"eval.every={spec['eval_every']}", "eval.stop_when_recovered=true"]
    else:
        fpb = int(compose(list(spec.get("overrides", []))).algo.frames_per_batch)
        common += ["eval.every=1000000", f"algo.total_frames={spec['iterations'] * fpb}"]
    cfg = compose(common + list(spec.get("overrides", [])))
    result: dict = {}

    def report(stats: dict) -> None:
        result.update(frames=int(stats["charts/frames"]), wall_s=time.perf_counter() - t_start)
        if first:
            emit(result, progress=True)

    with tempfile.TemporaryDirectory() as run_dir:
        trainer = Trainer(cfg, run_dir)
        trainer.fit(callback=report)
    hist = trainer.history
    steady = hist[1:] or hist
    per_iter = [h["time/collect_s"] + h["time/update_s"] for h in steady]
    frames = int(cfg.algo.frames_per_batch)
    result.update(
        kind="ours",
        recovered=bool(hist and hist[-1].get("eval/recovered", 0.0)),
        fps=frames * len(steady) / sum(per_iter),
        first_iteration_s=hist[0]["time/collect_s"] + hist[0]["time/update_s"],
        collect_s=sum(h["time/collect_s"] for h in steady) / len(steady),
        update_s=sum(h["time/update_s"] for h in steady) / len(steady),
        frames_per_batch=frames,
        num_envs=int(cfg.env.num_envs),
        peak_rss_mb=peak_rss_mb(),
        peak_cuda_mb=peak_cuda_mb(spec["device"]),
    )
    if first:
        # wall time and frames at the recovering evaluation (the final eval of fit() excluded)
        rec = next((h for h in hist if h.get("eval/recovered")), None)
        if rec is not None:
            result.update(frames=int(rec["charts/frames"]))
    emit(result)


def sb3_twin(cfg, *, threads: int = 1):
    """The Gymnasium twin the SB3 cells train on: one aircraft of the composed ``cfg``'s task,
    its env options (``cfg.env``, the seed spin of ``env=spin``: the ground, the failure
    penalty, the episode length, the handover draw) and its reward (``cfg.reward``, built by
    :func:`~harv_torchrl.training.builders.reward_stack`, as ``train.py`` builds it), so both
    pipelines train on one task. Refuses a reward the single-aircraft fast path cannot run
    (the SB3 figures would be of the slow path)."""
    import gymnasium as gym

    import harv_torchrl  # noqa: F401  (registers the env id)

    from ..envs.config import options_from_config
    from ..envs.gym_env import ENV_ID
    from ..training.builders import reward_stack

    opts = options_from_config(cfg.env, compile_plant=False, stagger_start=False)
    gamma = float(cfg.algo.gamma)
    # clones: the stack's own transforms would keep a link to a container that is gone
    transforms = [t.clone() for t in reward_stack(cfg.reward, gamma=gamma)]
    return gym.make(ENV_ID, transforms=transforms, threads=threads, fast=True, options=opts)


def _sb3_eval(model, venv, control_period: float, seconds: float) -> bool:
    """The trainer's deterministic seed-spin evaluation, flown by the SB3 policy."""
    import numpy as np

    from ..evaluation.scenarios import seed_env
    from ..evaluation.simulate import simulate

    env = seed_env({"control_period": control_period}, seconds=seconds)

    def policy(td):
        obs = venv.normalize_obs(td["observation"].numpy().astype(np.float32))
        action, _ = model.predict(obs, deterministic=True)
        return td.set("action", torch.as_tensor(action, dtype=td["observation"].dtype))

    return bool(simulate(env, policy).metrics()["recovered"][0])


def sb3_cell(spec: dict) -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    t_start = time.perf_counter()
    torch.set_num_threads(spec["threads"])
    cfg = compose(list(spec.get("overrides", [])))
    a, cp = cfg.algo, float(cfg.env.control_period)
    n_steps = int(spec.get("n_steps", 2048))
    # as many minibatches per epoch as train.py's batch has
    n_mb = max(int(a.frames_per_batch) // int(a.minibatch_size), 1)
    first = spec["mode"] == "first"
    if spec.get("env") == "numpy":  # the NumPy baseline env on the same task
        from .envs import numpy_task_env

        def make():
            return numpy_task_env(cp)
    else:

        def make():
            return sb3_twin(cfg, threads=spec["threads"])

    venv = VecNormalize(DummyVecEnv([make]), norm_obs=True, norm_reward=False, gamma=float(a.gamma))
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=n_steps,
        batch_size=max(n_steps // n_mb, 1),
        n_epochs=int(a.epochs),
        learning_rate=float(a.lr),
        gamma=float(a.gamma),
        gae_lambda=float(a.gae_lambda),
        clip_range=float(a.clip_epsilon),
        ent_coef=float(a.entropy_coeff),
        vf_coef=float(a.critic_coeff),
        max_grad_norm=float(a.max_grad_norm),
        policy_kwargs=dict(
            net_arch=dict(pi=[256, 128], vf=[256, 128]), activation_fn=torch.nn.Tanh
        ),
        device=spec["device"],
        seed=0,
        verbose=0,
    )
    model.set_logger(Logger(folder=None, output_formats=[]))  # no SB3-<date> dir in /tmp
    times = {"collect": [], "update": []}
    result: dict = {"recovered": False}

    class Clock(BaseCallback):
        def _on_rollout_start(self) -> None:
            now = time.perf_counter()
            if hasattr(self, "t_end"):
                times["update"].append(now - self.t_end)
            self.t_start = now

        def _on_rollout_end(self) -> None:
            self.t_end = time.perf_counter()
            times["collect"].append(self.t_end - self.t_start)
            result.update(frames=self.num_timesteps, wall_s=self.t_end - t_start)
            if first:
                n = len(times["collect"])
                if n % spec["eval_every"] == 0 and _sb3_eval(
                    model, venv, cp, float(cfg.eval.seconds)
                ):
                    result.update(recovered=True, wall_s=time.perf_counter() - t_start)
                    self.stop = True
                emit(result, progress=True)

        def _on_step(self) -> bool:
            return not getattr(self, "stop", False)

    iterations = 10**9 if first else spec["iterations"]
    t0 = time.perf_counter()
    model.learn(total_timesteps=iterations * n_steps, callback=Clock())
    learn_s = time.perf_counter() - t0
    rollouts = len(times["collect"])
    # Steady state, as train.py's row: without the first rollout and its update (first calls,
    # caches) when there are more.
    skip = 1 if rollouts > 1 and times["update"] else 0
    wall = learn_s - (times["collect"][0] + times["update"][0] if skip else 0.0)
    collect = sum(times["collect"][skip:])
    result.update(
        kind="sb3",
        env=spec.get("env", "twin"),
        fps=(rollouts - skip) * n_steps / wall,
        collect_s=collect / (rollouts - skip),
        update_s=(wall - collect) / (rollouts - skip),
        frames_per_batch=n_steps,
        num_envs=1,
        first_iteration_s=None,
        peak_rss_mb=peak_rss_mb(),
        peak_cuda_mb=None,
    )
    emit(result)


def profile_cell(spec: dict) -> None:
    """Where one collection step of the default pipeline goes: the plant's RK4 substeps alone,
    the whole env step (plant + outputs, reward terms, transforms, resets) and the policy."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from ..policies.networks import make_actor_critic
    from ..training.builders import make_env
    from .common import rate

    torch.set_num_threads(spec["threads"])
    cfg = compose([f"device={spec['device']}"] + list(spec.get("overrides", [])))
    dev = spec["device"]
    sync = torch.cuda.synchronize if dev.startswith("cuda") else (lambda: None)
    env = make_env(
        cfg.env,
        cfg.reward,
        gamma=float(cfg.algo.gamma),
        device=dev,
        seed=0,
        action=cfg.net.get("action", "position"),
        rate_scale=float(cfg.net.get("rate_scale", 1.0)),
    )
    actor, _ = make_actor_critic(cfg.net, env)
    base = env.base_env
    state = {"td": env.reset()}
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):

        def policy():
            actor(state["td"])

        def env_step():
            td = actor(state["td"])
            _, state["td"] = env.step_and_maybe_reset(td)

        env_step()  # compiles the plant
        td = state["td"]
        x, surfaces = td["plant_state"], td["surfaces"]
        u = torch.cat((surfaces, td["params", "thrust"].unsqueeze(-1)), -1)
        params = base.plant_params(td["params"])

        def plant():
            y = x
            for _ in range(base.substeps):
                y = base.step_plant(y, u, params)

        seconds = spec["seconds"]
        plant_ms = 1e3 / rate(plant, seconds, sync)
        policy_ms = 1e3 / rate(policy, seconds, sync)
        step_ms = 1e3 / rate(env_step, seconds, sync)
    emit(
        dict(
            kind="profile",
            n=base.num_envs,
            substeps=base.substeps,
            plant_ms=plant_ms,
            policy_ms=policy_ms,
            env_step_ms=step_ms - policy_ms,
            steps_per_batch=int(cfg.algo.frames_per_batch) // base.num_envs,
        )
    )
