"""The PPO training loop: TorchRL Collector -> GAE -> ClipPPOLoss minibatch epochs -> Adam.

Logging (TensorBoard tags): ``train/episode_return``, ``train/episode_length``,
``train/recovery_rate``, ``train/altitude_lost_ft``, ``train/time_to_recover_s``,
``train/ended_<reason>`` (fraction of finished episodes per termination reason),
``reward/<term>`` (per-step means of every env reward term and transform part),
``losses/{policy,value,entropy,approx_kl,clipfrac,explained_variance,grad_norm}``,
``charts/{lr,fps,frames}``, ``eval/<metric>`` and the ``eval/figure`` image; where the wall time
goes: ``time/{collect,update,eval}_s`` per iteration (seconds) and ``time/elapsed_s``.
Checkpoints every ``checkpoint.every`` iterations, on SIGINT/SIGTERM and at the end. The policy of
the best seed-spin evaluation so far is kept as ``best_policy.pt`` (with ``best_metrics.json``);
note that it is selected on the evaluation scenario itself. ``eval.stop_when_recovered`` ends
training at the first evaluation that recovers (time-to-solution benchmarks).
"""

from __future__ import annotations

import json
import math
import shutil
import signal
import time
from collections.abc import Callable
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.modules import set_recurrent_mode
from tqdm import tqdm

from ..envs import Termination
from ..evaluation.metrics import json_safe
from ..evaluation.scenarios import EVAL_TARGET_ALPHA, seed_env, states_env
from ..evaluation.simulate import simulate
from ..plotting import twelve_panel
from . import checkpoint as ckpt
from .builders import (
    Stateful,
    make_actor_critic,
    make_collector,
    make_env,
    make_logger,
    make_loss,
    make_optimizer,
    recurrent_module,
    recurrent_transforms,
    validate_algo,
)
from .errors import ConfigError, require
from .logging import RunLogger, flat_config, objective
from .policy_io import export_policy, find_obs_norm
from .teacher import dagger, validate_teacher


class _StopFlag:
    """SIGINT/SIGTERM set a flag; the loop checkpoints and exits after the current iteration.
    A second signal interrupts at once (the last checkpoint is still intact)."""

    def __init__(self) -> None:
        self.stop = False
        self._old = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread (e.g. a joblib worker thread)
                pass
        return self

    def _handle(self, signum, frame):
        if self.stop:
            raise KeyboardInterrupt
        self.stop = True
        tqdm.write(f"signal {signum}: checkpointing after this iteration (again to abort)")

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)


def _episode_stats(batch) -> dict[str, float]:
    nxt = batch["next"]
    done = nxt["done"].squeeze(-1)
    out: dict[str, float] = {}
    for k in nxt["reward_terms"].keys():
        out[f"reward/{k}"] = float(nxt["reward_terms", k].mean())
    if "reward_parts" in nxt.keys():
        for k in nxt["reward_parts"].keys():
            out[f"reward/part_{k}"] = float(nxt["reward_parts", k].mean())
    out["reward/total"] = float(nxt["reward"].mean())
    if done.any():
        rec = nxt["recovered"].squeeze(-1)[done]
        out["train/episode_return"] = float(nxt["episode_reward"].squeeze(-1)[done].mean())
        out["train/episode_length"] = float(nxt["step_count"].squeeze(-1)[done].float().mean())
        out["train/recovery_rate"] = float(rec.float().mean())
        out["train/failure_rate"] = float(nxt["terminated"].squeeze(-1)[done].float().mean())
        out["train/episodes"] = float(done.sum())
        reasons = nxt["termination_reason"].squeeze(-1)[done]
        for reason in Termination:
            if reason is not Termination.NONE:
                out[f"train/ended_{reason.name.lower()}"] = float(
                    (reasons == reason).float().mean()
                )
        if rec.any():
            out["train/altitude_lost_ft"] = float(
                nxt["altitude_lost"].squeeze(-1)[done][rec].mean()
            )
            out["train/time_to_recover_s"] = float(
                nxt["time_to_recover"].squeeze(-1)[done][rec].mean()
            )
    return out


def _explained_variance(batch) -> float:
    y, v = batch["value_target"], batch["state_value"]
    var = y.var()
    return float(1 - (y - v).var() / var) if var > 0 else float("nan")


class Trainer:
    """Owns the pipeline for one run; ``fit()`` trains and returns the final eval metrics."""

    def __init__(self, cfg: DictConfig, run_dir: str | Path) -> None:
        self.cfg = cfg
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        require(cfg.threads >= 1, f"threads must be >= 1, got {cfg.threads}")
        require(
            cfg.device in ("cpu", "cuda") or str(cfg.device).startswith("cuda:"),
            f"device {cfg.device!r} is not cpu or cuda[:N]",
        )
        if str(cfg.device).startswith("cuda") and not torch.cuda.is_available():
            raise ConfigError(
                f"device={cfg.device} requested but CUDA is not available "
                "(torch.cuda.is_available() is False); use device=cpu"
            )
        torch.set_num_threads(int(cfg.threads))
        torch.manual_seed(int(cfg.seed))
        self.algo = validate_algo(cfg.algo)
        self.device = str(cfg.device)
        self.env = make_env(
            cfg.env, cfg.reward, gamma=self.algo["gamma"], device=self.device, seed=int(cfg.seed)
        )
        self.actor, self.critic = make_actor_critic(
            cfg.net, self.env, critic_key=self.algo.get("critic_input", "observation")
        )
        # A recurrent actor: zero hidden states at every reset, carried by the collector.
        self.recurrent = recurrent_module(self.actor) is not None
        for t in recurrent_transforms(self.actor):
            self.env.append_transform(t)
        self.loss, self.gae = make_loss(self.algo, self.actor, self.critic)
        self.optim = make_optimizer(self.loss, self.algo)
        self.apg = None
        if self.algo.get("name") == "apg":  # analytic policy gradients through the env
            from .apg import APG

            require(
                not self.recurrent, "algo=apg trains MLP policies only (net.recurrent must be null)"
            )
            self.apg = APG(self.env, self.actor, self.critic, self.algo, find_obs_norm(self.env))
        self.frames, self.iteration = 0, 0
        self.best_score: tuple | None = None
        self._val_base = None
        val = cfg.eval.get("validation") or {}
        self.val_n, self.val_every = int(val.get("n", 0) or 0), int(val.get("every", 1) or 1)
        require(
            self.val_n >= 0 and self.val_every >= 1,
            f"eval.validation.n must be >= 0 and every >= 1, got {self.val_n}, {self.val_every}",
        )
        self.history: list[dict[str, float]] = []  # each iteration's logged scalars
        self._eval_base = None
        self._eval_frames = -1
        self.obs_norm = find_obs_norm(self.env)
        self.teacher = validate_teacher(self.algo.get("teacher"))
        self.teacher_stats: dict = {}
        self.critic_warmup = int(self.algo.get("critic_warmup_iters", 0) or 0)
        require(
            self.critic_warmup >= 0,
            f"algo.critic_warmup_iters must be >= 0, got {self.critic_warmup}",
        )
        if cfg.get("resume"):
            self._restore(cfg.resume)

    # ---------------------------------------------------------------- state
    def state(self) -> dict:
        return {
            "format": ckpt.FORMAT,
            "kind": "training",
            "frames": self.frames,
            "iteration": self.iteration,
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "optimizer": (
                self.apg.state_dict() if self.apg is not None else self.optim.state_dict()
            ),
            "obs_norm": self.obs_norm.state_dict() if self.obs_norm is not None else None,
            "torch_rng": torch.get_rng_state(),
            "env_rng": self.env.base_env.rng.get_state(),
            "config": OmegaConf.to_yaml(self.cfg),
        }

    def save(self) -> Path:
        return ckpt.atomic_save(self.state(), self.run_dir / ckpt.CHECKPOINT_NAME)

    def _restore(self, path) -> None:
        obj = ckpt.load(path)
        if obj.get("kind") != "training":
            raise ckpt.CheckpointError(
                f"{str(path)!r} is a policy export, not a training checkpoint"
            )
        try:
            self.actor.load_state_dict(obj["actor"])
            self.critic.load_state_dict(obj["critic"])
            (self.apg or self.optim).load_state_dict(obj["optimizer"])
        except (RuntimeError, ValueError, KeyError) as err:
            first = str(err).strip().splitlines()
            detail = next(
                (ln.strip() for ln in first if "size mismatch" in ln),
                first[0] if first else type(err).__name__,
            )
            raise ckpt.CheckpointError(
                f"checkpoint {str(path)!r} does not fit this run's networks (net.hidden="
                f"{list(self.cfg.net.hidden)}, critic_input={self.algo.get('critic_input')}): "
                f"{detail}; resume with the net it was trained with"
            ) from None
        if self.obs_norm is not None and obj["obs_norm"] is not None:
            self.obs_norm.load_state_dict(obj["obs_norm"])
        torch.set_rng_state(obj["torch_rng"])
        self.env.base_env.rng.set_state(obj["env_rng"])
        self.frames, self.iteration = int(obj["frames"]), int(obj["iteration"])

    # ---------------------------------------------------------------- eval
    def evaluate(self, tag: str = "eval") -> dict[str, float]:
        """Deterministic seed-spin flight (:func:`~harv_torchrl.evaluation.scenarios.seed_env`
        with this run's env options, flown by :func:`~harv_torchrl.evaluation.simulate.simulate`
        and scored by ``Record.metrics()``, as ``harv evaluate`` does); writes
        ``<tag>_figure.png`` into the run dir. Returns the metrics of
        :func:`~harv_torchrl.evaluation.metrics.trajectory_metrics` as floats (NaN where
        undefined, e.g. the altitude lost of an unrecovered flight), plus ``flight_time_s`` and
        ``termination_reason``."""
        from torchrl.envs import Compose, TransformedEnv

        if self._eval_base is None:  # built once, so a compiled plant is compiled once
            self._eval_base = seed_env(
                OmegaConf.to_container(self.cfg.env, resolve=True),
                seconds=float(self.cfg.eval.seconds),
                device=self.device,
                compile_plant=self.cfg.env.get("compile_plant", False),
            )
        parts = [self.obs_norm.frozen_copy()] if self.obs_norm is not None else []
        rec = simulate(TransformedEnv(self._eval_base, Compose(*parts)), Stateful(self.actor))
        metrics: dict = {
            k: bool(v[0]) if v.dtype == torch.bool else float(v[0])
            for k, v in rec.metrics().items()
        }
        metrics["flight_time_s"] = float(rec.t[rec.alive[0]].max())
        metrics["termination_reason"] = int(rec.end_reason[0])
        path = self.run_dir / f"{tag}_figure.png"
        twelve_panel(
            {"PPO": rec.trajectory(0, handover=base_hold(self.cfg))},
            path,
            title=f"Seed spin recovery after {self.frames:,} frames",
            targets={"alpha": EVAL_TARGET_ALPHA, "beta": 0.0, "mu": 0.0},
        )
        return metrics | {"figure": str(path)}

    def validate(self) -> dict[str, float]:
        """Deterministic flights of a validation split of the *training* distribution, drawn
        with :data:`VALIDATION_SEED` (neither the training banks' seed nor the benchmark's):
        ``eval.validation.n`` departures and ``eval.validation.spins`` spin handovers (rows
        1.. of a spin bank of that seed: noisy s0 held pro-spin, never the exact seed spin),
        nominal plant, alpha_d = 0.3 rad, ground a failure, up to ``eval.validation.seconds``
        each. Logged as ``eval/validation_*``; ``best_policy.pt`` is chosen on it by success
        rate, then by the mean log median altitude lost of the two groups."""
        from torchrl.envs import Compose, TransformedEnv

        from ..envs.departures import DepartureDistribution, departure_bank
        from ..envs.initial_conditions import spin_bank
        from ..evaluation.report import summarize_batch

        val = self.cfg.eval.validation
        n_dep, n_spin = int(val.n), int(val.get("spins", 0) or 0)
        if self._val_base is None:
            dist = DepartureDistribution.from_config(self.cfg.env.get("departures") or {})
            x, u = departure_bank(n_dep, dist, seed=VALIDATION_SEED, dtype=torch.float32)
            u = u[:, :3]
            if n_spin:
                from ..envs.seed import PRO_SPIN_SURFACES

                spins = spin_bank(
                    n_spin + 1,
                    seed=VALIDATION_SEED,
                    hold=float(self.cfg.env.get("hold_seconds", 30.0)),
                )[1:]
                x = torch.cat((x, spins))
                u = torch.cat((u, torch.tensor(PRO_SPIN_SURFACES).expand(n_spin, 3)))
            self._val_base = states_env(
                x,
                u,
                seconds=float(val.get("seconds", 60)),
                control_period=float(self.cfg.env.control_period),
                compile_plant=self.cfg.env.get("compile_plant", False),
                throttle=bool(self.cfg.env.get("throttle", False)),
            )
        parts = [self.obs_norm.frozen_copy()] if self.obs_norm is not None else []
        rec = simulate(
            TransformedEnv(self._val_base, Compose(*parts)),
            Stateful(self.actor),
            stop_when_settled=True,
        )
        m = rec.metrics()
        out = {"success_rate": float(m["recovered"].double().mean())}
        groups = {"": slice(0, n_dep)} | (
            {"spins_": slice(n_dep, n_dep + n_spin)} if n_spin else {}
        )
        logs = []
        for prefix, rows in groups.items():
            s = summarize_batch({k: v[rows] for k, v in m.items()}, rec.end_reason[rows])
            p50 = s["altitude_lost_ft"]["p50"]
            out[f"{prefix}success_rate" if prefix else "departures_success_rate"] = s[
                "success_rate"
            ]
            out[f"{prefix}altitude_lost_p50_ft"] = p50 if p50 is not None else float("nan")
            out[f"{prefix}time_to_recover_p50_s"] = s["time_to_recover_s"]["p50"] or float("nan")
            logs.append(math.log(p50) if p50 else math.inf)
        out["score"] = -sum(logs) / len(logs)
        return out

    # ---------------------------------------------------------------- loop
    def fit(self, callback: Callable[[dict[str, float]], None] | None = None) -> dict[str, float]:
        """Train to ``algo.total_frames`` (or a stop); ``callback(stats)`` after each
        iteration gets that iteration's scalars (with ``eval/recovered`` when it evaluated)."""
        a = self.algo
        total = int(a["total_frames"])
        logger = make_logger(self.cfg.logger, self.run_dir)
        remaining = total - self.frames
        metrics: dict[str, float] = {}
        with _StopFlag() as flag:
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
                )
                tqdm.write(
                    f"teacher {self.teacher['name']}: "
                    f"{self.teacher_stats['teacher/frames']:,} frames, imitation loss "
                    f"{self.teacher_stats['teacher/imitation_loss']:.4f}, "
                    f"{time.perf_counter() - t0:.0f} s"
                )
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
                    validate = self.val_n > 0 and self.iteration % self.val_every == 0
                    if evaluate or validate:
                        metrics = self._log_eval(
                            logger,
                            seed_spin=evaluate or not metrics,
                            validation=validate,
                            last=metrics,
                        )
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
        self.save()
        if self._eval_frames != self.frames:  # the final policy is evaluated once
            metrics = self._log_eval(logger, validation=self.val_n > 0)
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

    def _log_eval(
        self,
        logger: RunLogger,
        *,
        seed_spin: bool = True,
        validation: bool = False,
        last: dict | None = None,
    ) -> dict[str, float]:
        """Seed-spin evaluation and/or validation; logs ``eval/*`` and keeps the best policy
        (chosen on validation when it is on, else on the seed spin)."""
        m = (
            self.evaluate()
            if seed_spin
            else {k: v for k, v in (last or {}).items() if not k.startswith("validation_")}
        )
        if validation:
            m |= {f"validation_{k}": v for k, v in self.validate().items()}
        self._eval_frames = self.frames
        if self.val_n == 0 or validation:
            score = _eval_score(m)
            if self.best_score is None or score > self.best_score:
                self.best_score = score
                self._export(BEST_POLICY_NAME)
                best_fig = self.run_dir / "best_eval_figure.png"
                shutil.copyfile(m["figure"], best_fig)
                (self.run_dir / "best_metrics.json").write_text(
                    json.dumps(
                        json_safe(m) | {"frames": self.frames, "figure": str(best_fig)}, indent=2
                    )
                )
        logger.scalars(
            {
                f"eval/{k}": float(v)
                for k, v in m.items()
                if k != "figure" and (seed_spin or k.startswith("validation_"))
            },
            self.frames,
        )
        if seed_spin:
            logger.image("eval/figure", m["figure"], self.frames)
        return m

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
        """PPO iterations: ``(frames, stats)`` per collected batch (the collector is shut down
        when the generator is closed)."""
        collector = make_collector(
            self.env, self.actor, self.algo, total_frames=remaining, device=self.device
        )
        try:
            t0 = time.perf_counter()
            for batch in collector:
                t1 = time.perf_counter()
                stats = self._update(batch)
                stats["time/collect_s"] = t1 - t0
                t0 = time.perf_counter()
                stats["time/update_s"] = t0 - t1
                yield batch.numel(), stats
                t0 = time.perf_counter()
        finally:
            collector.shutdown()

    def _apg_steps(self, remaining: int, stop: Callable[[], bool]):
        """APG windows: ``(frames, stats)`` per differentiated window (:mod:`.apg`)."""
        for frames, stats, batch in self.apg.windows(remaining, self._lr, stop):
            yield frames, _episode_stats(batch) | stats

    def _lr(self) -> float:
        a = self.algo
        if a["lr_schedule"] == "linear":
            return a["lr"] * max(1.0 - self.frames / float(a["total_frames"]), 0.0)
        return a["lr"]

    def _rescore(self, batch) -> None:
        """The behaviour log-probabilities PPO's ratio divides by (``algo.behaviour_log_prob``).

        The collector stores the log-probability of the sampled pre-tanh value; the loss
        recomputes it from the action, inverting tanh. Where float32 tanh saturated (the mean
        far past the bound, as after a bang-bang teacher) the inversion lands near
        atanh(1 - eps) ~ 8.3, not on the sample, and the two differ by hundreds: those frames'
        ratios start near exp(-hundreds) (no gradient) and a few near exp(+hundreds) (a huge
        one). ``collected`` keeps the collector's values (TorchRL's default); ``rescored``
        recomputes them by the loss's path (``actor.get_dist(...).log_prob(action)``), so every
        ratio starts at 1; ``drop_unscorable`` also rescores, then frames whose two values
        differ by more than :data:`UNSCORABLE_NATS` get a ratio of exp(-50): no policy gradient
        (they still train the critic). ``net.loc_bound`` keeps samples where tanh inverts.
        Logs ``losses/unscorable_fraction`` (frames over that gap) in every mode; with
        ``collected``, which changes nothing, it is estimated on the first aircraft's rows
        (about 4,096 frames; scoring the whole 32,768-frame batch cost 68 ms, 3 % of an
        iteration on one CPU thread)."""
        key = self.loss.tensor_keys.sample_log_prob
        mode = self.algo.get("behaviour_log_prob", "collected")
        if mode == "collected":  # (N aircraft, T steps): whole rows, so recurrent actors work too
            batch = batch[: max(1, -(-_DIAGNOSTIC_FRAMES // batch.shape[-1]))]
        with set_recurrent_mode(self.recurrent):
            lp = self.actor.get_dist(batch).log_prob(batch["action"])
        old = batch.get(key)
        lp = lp.reshape(old.shape)
        unscorable = (lp - old).abs() > UNSCORABLE_NATS
        self._unscorable = float(unscorable.float().mean())
        if mode == "rescored":
            batch.set(key, lp)
        elif mode == "drop_unscorable":
            batch.set(key, torch.where(unscorable, lp + 50.0, lp))

    def _update(self, batch) -> dict[str, float]:
        a = self.algo
        stats = _episode_stats(batch)
        with torch.no_grad():
            self._rescore(batch)
            self.gae(batch)
        stats["losses/explained_variance"] = _explained_variance(batch)
        stats["losses/unscorable_fraction"] = self._unscorable
        # Only what the loss reads: indexing all ~116 leaves of the batch per minibatch cost a
        # quarter of the update (14 ms of 56 ms per 4,096-frame minibatch on one CPU thread).
        keys = list(dict.fromkeys([*self.loss.in_keys, "advantage", "value_target"]))
        data = batch.select(*keys, strict=False)
        # A recurrent actor learns from whole rows (one aircraft's frames_per_batch / num_envs
        # consecutive steps, truncated BPTT from the hidden state collected at the row's start);
        # an MLP from shuffled frames.
        flat = data if self.recurrent else data.reshape(-1)
        rows = max(1, int(a["minibatch_size"]) // data.shape[-1]) if self.recurrent else None
        lr = self._lr()
        for group in self.optim.param_groups:
            group["lr"] = lr
        sums: dict[str, float] = {}
        count = 0
        mb = rows if self.recurrent else int(a["minibatch_size"])
        # After a teacher's warm start the critic knows nothing of the imitation's values: the
        # first critic_warmup_iters iterations fit only the critic, so the first policy
        # gradients do not follow random advantages away from the imitation.
        critic_only = self.teacher is not None and self.iteration < self.critic_warmup
        stats["losses/critic_only"] = float(critic_only)
        for _ in range(int(a["epochs"])):
            for idx in torch.randperm(flat.shape[0], device=flat.device).split(mb):
                with set_recurrent_mode(self.recurrent):
                    out = self.loss(flat[idx])
                loss = out["loss_critic"]
                if not critic_only:
                    loss = loss + out["loss_objective"]
                    if "loss_entropy" in out.keys():
                        loss = loss + out["loss_entropy"]
                self.optim.zero_grad(set_to_none=True)
                loss.backward()
                gn = torch.nn.utils.clip_grad_norm_(
                    self.loss.parameters(), float(a["max_grad_norm"])
                )
                self.optim.step()
                count += 1
                for key, name in (
                    ("loss_objective", "policy"),
                    ("loss_critic", "value"),
                    ("entropy", "entropy"),
                    ("kl_approx", "approx_kl"),
                    ("clip_fraction", "clipfrac"),
                ):
                    if key in out.keys():
                        sums[name] = sums.get(name, 0.0) + float(out[key].detach().mean())
                sums["grad_norm"] = sums.get("grad_norm", 0.0) + float(gn)
        stats.update({f"losses/{k}": v / count for k, v in sums.items()})
        stats["charts/lr"] = lr
        if not math.isfinite(stats.get("losses/value", 0.0)):
            raise FloatingPointError("value loss became non-finite; lower algo.lr")
        return stats


BEST_POLICY_NAME = "best_policy.pt"
#: Gap (nats) between the collector's and the loss's log-probability of a frame beyond which
#: the frame counts as unscorable (``algo.behaviour_log_prob``).
UNSCORABLE_NATS: float = 1.0
#: Frames ``losses/unscorable_fraction`` is estimated on when the log-probabilities are kept.
_DIAGNOSTIC_FRAMES: int = 4096


#: Generator seed of the trainer's validation departures (training bank: 0; benchmark: 1,000,003+).
VALIDATION_SEED: int = 500_009


def _eval_score(m: dict) -> tuple:
    """Order of evaluations for ``best_policy.pt``: with validation, the validation success
    rate, then less median altitude lost; without, the seed spin: recovered first, then less
    altitude lost; unrecovered ones by their minimum altitude (ground impact last).
    Validation: success rate, then ``validation_score`` (minus the mean log median altitude
    lost of departures and spins, so a 10 % gain counts the same in either group)."""
    if "validation_success_rate" in m:
        return (2, m["validation_success_rate"], m["validation_score"])
    if m["recovered"]:
        return (1, -m["altitude_lost_ft"])
    return (0, m["min_altitude_ft"])


def base_hold(cfg) -> float:
    return float(cfg.env.get("hold_seconds", 30.0))
