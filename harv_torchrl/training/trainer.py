"""The PPO training loop: TorchRL Collector -> GAE -> ClipPPOLoss minibatch epochs -> Adam.

Logging (TensorBoard tags): ``train/episode_return``, ``train/episode_length``,
``train/recovery_rate``, ``train/altitude_lost_ft``, ``train/time_to_recover_s``,
``train/ended_<reason>`` (fraction of finished episodes per termination reason),
``reward/<term>`` (per-step means of every env reward term and transform part),
``losses/{policy,value,entropy,approx_kl,clipfrac,explained_variance,grad_norm}`` and, with
``algo.smoothness``, ``losses/smooth_{temporal,spatial}``, with ``algo.demos``,
``losses/demo{,_weight}`` and ``demos/*``; ``charts/{lr,fps,frames}``,
``eval/<metric>`` (every metric of ``harv evaluate``'s seed-spin table, smoothness included) and
the ``eval/figure`` image; where the wall time goes: ``time/{collect,update,eval}_s`` per
iteration (seconds) and ``time/elapsed_s``. Checkpoints every ``checkpoint.every`` iterations,
on SIGINT/SIGTERM and at the end. ``best_policy.pt`` (with ``best_metrics.json``) is the best
policy so far on the validation split (``eval.validation``), or on the seed spin itself when
validation is off. ``eval.stop_when_recovered`` ends training at the first evaluation that
recovers (time-to-solution benchmarks).

The parts: :mod:`.schema` (the config, checked once), :mod:`.ppo_update` (one PPO update),
:mod:`.smoothness` (its regulariser), :mod:`.demo_loss` (the optimiser's demonstrations),
:mod:`.teacher` (the warm start), :mod:`.periodic_eval`
(the evaluations and the best policy), :mod:`.stats` (the ``train/*`` and ``reward/*``
scalars), :mod:`.stop` (SIGINT/SIGTERM) and :mod:`.checkpoint` (the training state).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import torch
import yaml
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from ..checks import ConfigError
from ..outputs import warn, write_atomic
from ..policies.checkpoint import CHECKPOINT_NAME, atomic_save
from ..policies.networks import make_actor_critic, recurrent_module, recurrent_transforms
from ..policies.policy_io import export_policy, find_obs_norm
from ..transforms.surface_rate import find_command_transform
from . import checkpoint as ckpt
from .builders import make_env, make_logger, make_loss, make_optimizer
from .colored_noise import ColoredExploration, exploration_policy
from .demo_loss import DemoLoss
from .logging import RunLogger, flat_config, objective
from .periodic_eval import BEST_FILES, PeriodicEval, selection_settings
from .ppo_update import PPOUpdate, ppo_iterations, scheduled_lr
from .run_dir import config_diff
from .schema import validate_config
from .smoothness import Smoothness
from .stats import episode_stats
from .stop import StopFlag
from .teacher import dagger


class Trainer:
    """Owns the pipeline for one run; ``fit()`` trains and returns the final eval metrics."""

    def __init__(self, cfg: DictConfig, run_dir: str | Path) -> None:
        # Every rule of every group, once, before any work (schema.py).
        checked = validate_config(cfg)
        self.algo, action = checked.algo, checked.net["action"]
        rate_scale = checked.net["rate_scale"]
        self.cfg = cfg
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if str(cfg.device).startswith("cuda") and not torch.cuda.is_available():
            raise ConfigError(
                f"device={cfg.device} requested but CUDA is not available "
                "(torch.cuda.is_available() is False); use device=cpu"
            )
        torch.set_num_threads(int(cfg.threads))
        torch.manual_seed(int(cfg.seed))
        self.device = str(cfg.device)
        self.env = make_env(
            cfg.env,
            cfg.reward,
            gamma=self.algo["gamma"],
            device=self.device,
            seed=int(cfg.seed),
            action=action,
            rate_scale=rate_scale,
        )
        self.actor, self.critic = make_actor_critic(
            cfg.net, self.env, critic_key=self.algo.get("critic_input", "observation")
        )
        # A recurrent actor: zero hidden states at every reset, carried by the collector.
        self.recurrent = recurrent_module(self.actor) is not None
        for t in recurrent_transforms(self.actor):
            self.env.append_transform(t)
        # What the collector flies: the actor, or the actor with colored noise (.colored_noise).
        self.explorer = exploration_policy(
            self.actor,
            self.algo["exploration"],
            n_envs=self.env.batch_size.numel(),
            seed=int(cfg.seed),
            recurrent=self.recurrent,
            device=self.device,
        )
        self.loss, self.gae = make_loss(self.algo, self.actor, self.critic)
        self.optim = make_optimizer(self.loss, self.algo)
        self.smoothness = Smoothness(self.actor, self.algo["smoothness"], recurrent=self.recurrent)
        self.obs_norm = find_obs_norm(self.env)
        self.demos = DemoLoss(
            self.actor,
            self.algo["demos"],
            OmegaConf.to_container(cfg.env, resolve=True),
            recurrent=self.recurrent,
            seed=int(cfg.seed),
            command=find_command_transform(self.env),
        )
        self.ppo = PPOUpdate(
            self.actor,
            self.loss,
            self.gae,
            self.optim,
            self.algo,
            recurrent=self.recurrent,
            smoothness=self.smoothness,
            demos=self.demos,
            obs_norm=self.obs_norm,
        )
        self.apg = None
        if self.algo.get("name") == "apg":  # analytic policy gradients through the env
            from .apg import APG

            self.apg = APG(self.env, self.actor, self.critic, self.algo, find_obs_norm(self.env))
        self.frames, self.iteration = 0, 0
        self.evals = PeriodicEval(cfg, self.run_dir, self.device, self.actor, self.obs_norm)
        self.history: list[dict[str, float]] = []  # each iteration's logged scalars
        self.teacher = self.algo["teacher"] if self.algo["teacher"]["name"] else None
        self.teacher_stats: dict = {}
        self.critic_warmup = self.algo["critic_warmup_iters"]
        if cfg.get("resume"):
            self._restore(cfg.resume)

    # ---------------------------------------------------------------- state
    def state(self) -> dict:
        best = None
        if self.evals.best_score is not None:
            best = {
                "score": list(self.evals.best_score),
                "selection": selection_settings(self.cfg),
            }
        return ckpt.training_state(config=OmegaConf.to_yaml(self.cfg), best=best, **self._parts())

    def save(self) -> Path:
        return atomic_save(self.state(), self.run_dir / CHECKPOINT_NAME)

    def _restore(self, path) -> None:
        parts = self._parts()
        del parts["frames"], parts["iteration"]
        self.frames, self.iteration, saved = ckpt.restore_training(
            path,
            hidden=self.cfg.net.hidden,
            critic_input=self.algo.get("critic_input"),
            action=self.cfg.net.get("action", "position"),
            rate_scale=float(self.cfg.net.get("rate_scale", 1.0)),
            **parts,
        )
        changed = config_changes(saved["config"], self.cfg)
        if changed:
            more = f" and {len(changed) - 5} more" if len(changed) > 5 else ""
            warn(
                f"resuming {str(path)!r} with a config that differs from the one it was "
                f"trained with in {', '.join(changed[:5])}{more}; the run goes on with the "
                "new values"
            )
        self._resume_best(saved["best"], Path(saved["dir"]))

    def _resume_best(self, best: dict | None, old_dir: Path) -> None:
        """Carry the best policy so far into the resumed run: its score, when it was scored
        under this run's :func:`selection_settings`, and (resuming into another directory)
        its files, so ``best_policy.pt`` is replaced only by a better one."""
        had = (old_dir / BEST_FILES[0]).is_file()
        if best is None:
            if had:
                warn(
                    f"the checkpoint in {str(old_dir)!r} does not store the score of its "
                    "best_policy.pt (written by an older version); the next evaluation "
                    "chooses the best policy afresh"
                )
            return
        if best["selection"] != selection_settings(self.cfg):
            warn(
                "the resumed run's evaluation settings differ from those its best_policy.pt "
                "was chosen under; the next evaluation chooses the best policy afresh"
            )
            return
        if not had:
            return  # nothing to keep: the next evaluation writes one
        if old_dir.resolve() != self.run_dir.resolve():
            for name in BEST_FILES:
                if (old_dir / name).is_file():
                    write_atomic(self.run_dir / name, (old_dir / name).read_bytes())
        self.evals.best_score = tuple(best["score"])

    def _parts(self) -> dict:
        """What a training checkpoint holds (:func:`~.checkpoint.training_state`)."""
        return dict(
            frames=self.frames,
            iteration=self.iteration,
            actor=self.actor,
            critic=self.critic,
            optimizer=self.apg if self.apg is not None else self.optim,
            obs_norm=self.obs_norm,
            env=self.env,
            generators=(
                {"exploration": self.explorer.generator}
                if isinstance(self.explorer, ColoredExploration)
                else None
            ),
        )

    # ---------------------------------------------------------------- loop
    def fit(self, callback: Callable[[dict[str, float]], None] | None = None) -> dict[str, float]:
        """Train to ``algo.total_frames`` (or a stop); ``callback(stats)`` after each
        iteration gets that iteration's scalars (with ``eval/recovered`` when it evaluated)."""
        a = self.algo
        total = int(a["total_frames"])
        logger = make_logger(self.cfg.logger, self.run_dir)
        remaining = total - self.frames
        metrics: dict[str, float] = {}
        with StopFlag() as flag:
            if self.demos.active and remaining > 0:  # computed once, then cached (.demos)
                with flag.immediate():  # minutes of optimisation the first time: stop at once
                    logger.scalars(self.demos.prepare(log=tqdm.write), self.frames)
            if (
                self.teacher is not None
                and self.frames == 0
                and self.iteration == 0
                and remaining > 0
            ):
                t0 = time.perf_counter()
                self.teacher_stats = dagger(
                    self.env,
                    self.actor,
                    self.obs_norm,
                    self.teacher,
                    log=logger.scalars,
                    seed=int(self.cfg.seed),
                    should_stop=lambda: flag.stop,
                    smoothness=self.smoothness,
                    demos=self.demos,
                )
                tqdm.write(
                    f"teacher {self.teacher['name']}: "
                    f"{self.teacher_stats['teacher/frames']:,} frames, imitation loss "
                    f"{self.teacher_stats['teacher/imitation_loss']:.4f}, "
                    f"{time.perf_counter() - t0:.0f} s"
                )
            self.demos.start_from_demonstrations(self.env)  # after the warm start (resets)
            if remaining > 0 and not flag.stop:
                steps = (
                    self._apg_steps(remaining, lambda: flag.stop)
                    if self.apg is not None
                    else self._ppo_steps(remaining)
                )
                bar = tqdm(
                    total=total,
                    initial=self.frames,
                    unit="frame",
                    dynamic_ncols=True,
                    disable=not self.cfg.progress,
                )
                stop_when_recovered = bool(self.cfg.eval.get("stop_when_recovered", False))
                t_start = t_last = time.perf_counter()
                for n, stats in steps:
                    self.frames += n
                    self.iteration += 1
                    now = time.perf_counter()
                    stats["charts/fps"] = n / max(now - t_last, 1e-9)
                    stats["charts/frames"] = self.frames
                    evaluate = self.iteration % int(self.cfg.eval.every) == 0
                    validate = self.evals.val_n > 0 and self.iteration % self.evals.val_every == 0
                    if evaluate or validate:
                        kept = self.evals.best_score
                        metrics = self._log_eval(
                            logger,
                            seed_spin=evaluate or not metrics,
                            validation=validate,
                            last=metrics,
                        )
                        if self.evals.best_score != kept:  # the kept files and their score
                            self.save()  # together, so a resume after a crash keeps both
                        stats["time/eval_s"] = time.perf_counter() - now
                    t_last = time.perf_counter()
                    stats["time/elapsed_s"] = t_last - t_start
                    self.history.append(
                        stats | {"eval/recovered": float(metrics["recovered"])}
                        if evaluate
                        else stats
                    )
                    logger.scalars(stats, self.frames)
                    if callback is not None:
                        callback(self.history[-1])
                    bar.update(n)
                    bar.set_postfix(
                        fps=f"{stats['charts/fps']:.0f}",
                        rec=f"{stats.get('train/recovery_rate', float('nan')):.2f}",
                        ret=f"{stats.get('train/episode_return', float('nan')):.0f}",
                    )
                    if self.iteration % int(self.cfg.checkpoint.every) == 0:
                        self.save()
                    if flag.stop or (evaluate and stop_when_recovered and metrics["recovered"]):
                        break
                bar.close()
                steps.close()
            # Still under the flag: a first signal now lets the final evaluation finish with
            # its checkpoint, so the kept files never get ahead of the saved best score.
            self.save()
            if self.evals.frames != self.frames:  # the final policy is evaluated once
                metrics = self._log_eval(logger, validation=self.evals.val_n > 0)
                self.save()  # with the best score that evaluation may have set
            self._export()
        keys = (
            "recovered",
            "altitude_lost_ft",
            "time_to_recover_s",
            "validation_score",
            "validation_success_rate",
            "validation_altitude_lost_p50_ft",
            "validation_spins_altitude_lost_p50_ft",
        )
        final = {f"hparam/{k}": float(metrics[k]) for k in keys if k in metrics}
        final |= {"hparam/objective": objective(metrics), "hparam/frames": float(self.frames)}
        logger.hparams(flat_config(self.cfg), final)
        logger.close()
        return metrics

    def _log_eval(self, logger: RunLogger, **kw) -> dict[str, float]:
        """:meth:`.periodic_eval.PeriodicEval.log` at the current frames."""
        return self.evals.log(logger, self.frames, self._export, **kw)

    def _export(self, name: str | None = None) -> None:
        """The current policy with its config into the run dir (``policy.pt`` or ``name``)."""
        export_policy(
            self.run_dir,
            self.actor,
            self.env,
            OmegaConf.to_yaml(self.cfg),
            OmegaConf.to_container(self.cfg.net, resolve=True),
            OmegaConf.to_container(self.cfg.env, resolve=True),
            self.frames,
            **({"name": name} if name else {}),
        )

    def _ppo_steps(self, remaining: int):
        """:func:`.ppo_update.ppo_iterations` of :meth:`_update` (lazy, like any generator)."""
        return ppo_iterations(
            self.env, self.explorer, self.algo, remaining, self.device, self._update
        )

    def _apg_steps(self, remaining: int, stop: Callable[[], bool]):
        """APG windows: ``(frames, stats)`` per differentiated window (:mod:`.apg`)."""
        for frames, stats, batch in self.apg.windows(remaining, self._lr, stop):
            yield frames, episode_stats(batch) | stats

    def _lr(self) -> float:
        return scheduled_lr(self.algo, self.frames)

    def _rescore(self, batch) -> None:
        """:meth:`.ppo_update.PPOUpdate.rescore` (``algo.behaviour_log_prob``)."""
        self.ppo.rescore(batch)

    def _update(self, batch) -> dict[str, float]:
        # After a teacher's warm start the critic knows nothing of the imitation's values: the
        # first critic_warmup_iters iterations fit only the critic, so the first policy
        # gradients do not follow random advantages away from the imitation.
        critic_only = self.teacher is not None and self.iteration < self.critic_warmup
        return self.ppo.update(
            batch,
            lr=self._lr(),
            critic_only=critic_only,
            demo_weight=self.demos.weight_at(self.iteration) if self.demos.active else 0.0,
        )


def config_changes(saved_yaml: str | None, cfg) -> list[str]:
    """:func:`~.run_dir.config_diff` of a checkpoint's config (YAML) and ``cfg``: the keys that
    differ (``resume``, ``threads``, ``progress`` aside). Empty for a checkpoint without a
    config; every key where its text is not a config."""
    if not saved_yaml:
        return []
    try:
        old = yaml.safe_load(saved_yaml)
    except yaml.YAMLError:
        old = None
    if not isinstance(old, dict):
        return sorted(flat_config(cfg))
    return config_diff(old, cfg)


__all__ = ["Trainer", "config_changes"]
