"""The trainer's periodic evaluations: the deterministic seed-spin flight (``eval/<metric>``,
``eval/figure``) and the validation flights of a held-out split of the training distribution
(``eval/validation_*``), and the keeping of the best policy so far as ``best_policy.pt`` (with
``best_metrics.json`` and ``best_eval_figure.png``), chosen on validation when it is on, else on
the seed spin (then on the evaluation scenario itself)."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictSequential

from ..evaluation.metrics import json_safe
from ..evaluation.scenarios import EVAL_TARGET_ALPHA, seed_env, states_env
from ..evaluation.simulate import simulate
from ..outputs import write_atomic
from ..plotting import twelve_panel
from ..policies.checkpoint import BEST_POLICY_NAME
from ..policies.networks import Stateful, command_policy
from ..policies.policy_io import frozen_normalizer
from ..transforms.surface_rate import command_transform
from .logging import RunLogger

#: Generator seed of the trainer's validation departures (training bank: 0; benchmark: 1,000,003+).
VALIDATION_SEED: int = 500_009


def validation_draws(
    env_cfg, n_departures: int, n_spins: int, *, seed: int = VALIDATION_SEED
) -> tuple[torch.Tensor, torch.Tensor]:
    """The handover states ``(n, 13)`` and surfaces ``(n, 3)`` of a validation split of the
    training distribution ``env_cfg`` (``cfg.env``): ``n_departures`` departures of its
    departure distribution, then ``n_spins`` spin handovers (rows 1.. of a spin bank of
    ``seed``, held pro-spin for its ``hold_seconds``: never the exact seed spin), float32."""
    from ..envs.departures import DepartureDistribution, departure_bank
    from ..envs.initial_conditions import spin_bank
    from ..envs.seed import PRO_SPIN_SURFACES

    xs, us = [], []
    if n_departures:
        dist = DepartureDistribution.from_config(env_cfg.get("departures") or {})
        x, u = departure_bank(n_departures, dist, seed=seed, dtype=torch.float32)
        xs.append(x)
        us.append(u[:, :3])
    if n_spins:
        hold = float(env_cfg.get("hold_seconds", 30.0))
        xs.append(spin_bank(n_spins + 1, seed=seed, hold=hold)[1:])
        us.append(torch.tensor(PRO_SPIN_SURFACES).expand(n_spins, 3))
    return torch.cat(xs), torch.cat(us)


class PeriodicEval:
    """The evaluations of one run of ``actor`` (its observations normalised by a frozen copy of
    ``obs_norm``); their envs are built once, at the first flight."""

    def __init__(self, cfg: DictConfig, run_dir: Path, device: str, actor, obs_norm) -> None:
        self.cfg, self.run_dir, self.device = cfg, run_dir, device
        self.actor, self.obs_norm = actor, obs_norm
        self._eval_base = None
        self._val_base = None
        val = cfg.eval.get("validation") or {}  # checked by schema.validate_config
        self.val_n, self.val_every = int(val.get("n", 0)), int(val.get("every", 20))
        self.best_score: tuple | None = None
        self.frames = -1  # training frames at the last evaluation
        # an actor that observes its last command (net.action=position_observed or rate) flies
        # these position envs through command_policy / command_transform
        net = cfg.get("net") or {}
        self.action = net.get("action", "position")
        self.rate_scale = float(net.get("rate_scale", 1.0))
        self.period = float(cfg.env.control_period)

    def seed_spin(self, frames: int, tag: str = "eval") -> dict[str, float]:
        """Deterministic seed-spin flight (:func:`~harv_torchrl.evaluation.scenarios.seed_env`
        with this run's env options, flown by :func:`~harv_torchrl.evaluation.simulate.simulate`
        and scored by ``Record.metrics()``, as ``harv evaluate`` does); writes
        ``<tag>_figure.png`` into the run dir (titled with ``frames``). Returns the metrics of
        :func:`~harv_torchrl.evaluation.metrics.trajectory_metrics` as floats (NaN where
        undefined, e.g. the altitude lost of an unrecovered flight), plus ``flight_time_s`` and
        ``termination_reason``."""
        if self._eval_base is None:  # built once (the fast path does not compile a plant)
            self._eval_base = seed_env(
                OmegaConf.to_container(self.cfg.env, resolve=True),
                seconds=float(self.cfg.eval.seconds),
                device=self.device,
            )
        # One aircraft, so simulate flies it on the single-aircraft fast path; the policy
        # normalises its observation itself, with the statistics export_policy would save.
        policy = self.actor
        if self.obs_norm is not None and self.obs_norm.initialized:
            policy = TensorDictSequential(frozen_normalizer(self.obs_norm), policy)
        policy = command_policy(Stateful(policy), self.action, self.period, self.rate_scale)
        rec = simulate(self._eval_base, policy)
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
            title=f"Seed spin recovery after {frames:,} frames",
            targets={"alpha": EVAL_TARGET_ALPHA, "beta": 0.0, "mu": 0.0},
        )
        return metrics | {"figure": str(path)}

    def validation(self) -> dict[str, float]:
        """Deterministic flights of a validation split of the *training* distribution, drawn
        with :data:`VALIDATION_SEED` (neither the training banks' seed nor the benchmark's):
        ``eval.validation.n`` departures and ``eval.validation.spins`` spin handovers (rows
        1.. of a spin bank of that seed: noisy s0 held pro-spin, never the exact seed spin),
        nominal plant, alpha_d = 0.3 rad, ground a failure, up to ``eval.validation.seconds``
        each. Logged as ``eval/validation_*``; ``best_policy.pt`` is chosen on it by success
        rate, then by ``score``: minus the mean log median altitude lost of the two groups,
        less :func:`smoothness_penalty` with ``eval.validation.smoothness`` > 0 (then every
        flight lasts the whole ``seconds``, so chatter after the recovery counts)."""
        from torchrl.envs import Compose, TransformedEnv

        from ..evaluation.tables import summarize_batch

        val = self.cfg.eval.validation
        n_dep, n_spin = int(val.n), int(val.get("spins", 0) or 0)
        if self._val_base is None:
            x, u = validation_draws(self.cfg.env, n_dep, n_spin)
            self._val_base = states_env(
                x,
                u,
                seconds=float(val.get("seconds", 60)),
                control_period=float(self.cfg.env.control_period),
                compile_plant=self.cfg.env.get("compile_plant", False),
                throttle=bool(self.cfg.env.get("throttle", False)),
            )
        weight = float(val.get("smoothness", 0.0) or 0.0)
        command = command_transform(self.action, self.period, self.rate_scale)
        parts = [command] if command is not None else []
        parts += [self.obs_norm.frozen_copy()] if self.obs_norm is not None else []
        rec = simulate(
            TransformedEnv(self._val_base, Compose(*parts)),
            Stateful(self.actor),
            stop_when_settled=weight == 0,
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
            logs.append(p50)
        tv = m["control_total_variation"].double()
        out["total_variation_p90_rad"] = float(torch.nanquantile(tv, 0.9)) if len(tv) else 0.0
        out["altitude_score"] = altitude_score(logs)
        out["smoothness_penalty"] = smoothness_penalty(
            out["total_variation_p90_rad"], weight, float(val.get("tv_allowance", 10.0))
        )
        out["score"] = out["altitude_score"] - out["smoothness_penalty"]
        return out

    def log(
        self,
        logger: RunLogger,
        frames: int,
        export: Callable[[str], None],
        *,
        seed_spin: bool = True,
        validation: bool = False,
        last: dict | None = None,
    ) -> dict[str, float]:
        """Seed-spin evaluation and/or validation; logs ``eval/*`` and keeps the best policy
        (chosen on validation when it is on, else on the seed spin; ``export(name)`` writes it).
        A validation that keeps a new best on an iteration without a seed-spin evaluation flies
        the seed spin too, so ``best_metrics.json`` and ``best_eval_figure.png`` describe the
        kept policy, not the last one evaluated."""
        m = (
            self.seed_spin(frames)
            if seed_spin
            else {k: v for k, v in (last or {}).items() if not k.startswith("validation_")}
        )
        if validation:
            m |= {f"validation_{k}": v for k, v in self.validation().items()}
        self.frames = frames
        if self.val_n == 0 or validation:
            score = eval_score(m)
            if self.best_score is None or score > self.best_score:
                if not seed_spin:  # the kept record and figure are this policy's own flight
                    m = self.seed_spin(frames) | {
                        k: v for k, v in m.items() if k.startswith("validation_")
                    }
                    seed_spin = True
                self.best_score = score
                export(BEST_POLICY_NAME)
                best_fig = self.run_dir / "best_eval_figure.png"
                write_atomic(best_fig, Path(m["figure"]).read_bytes())
                best = json_safe(m) | {"frames": frames, "figure": str(best_fig)}
                write_atomic(self.run_dir / "best_metrics.json", json.dumps(best, indent=2))
        logger.scalars(
            {
                f"eval/{k}": float(v)
                for k, v in m.items()
                if k != "figure" and (seed_spin or k.startswith("validation_"))
            },
            frames,
        )
        if seed_spin:
            logger.image("eval/figure", m["figure"], frames)
        return m


#: Env options that change how the training aircraft fly but not the evaluations' flights.
_TRAINING_ONLY_ENV = ("num_envs", "compile_plant", "stagger_start", "validate_actions")
#: The files that hold the best policy so far and how it flew.
BEST_FILES: tuple[str, ...] = (BEST_POLICY_NAME, "best_metrics.json", "best_eval_figure.png")


def selection_settings(cfg) -> dict:
    """What :func:`eval_score` of a run depends on beside the policy: the validation block
    (less how often it runs), the seed spin's length when validation is off, and the env
    options the evaluation flights are built from. Two runs whose settings are equal score
    the same policy the same, so a resumed run may keep the best score it was saved with."""
    ev = OmegaConf.to_container(cfg.eval, resolve=True)
    val = {k: v for k, v in (ev.get("validation") or {}).items() if k != "every"}
    env = OmegaConf.to_container(cfg.env, resolve=True)
    out = {
        "validation": val,
        "env": {k: v for k, v in env.items() if k not in _TRAINING_ONLY_ENV},
    }
    if not val.get("n"):
        out["seconds"] = ev.get("seconds")
    return out


def eval_score(m: dict) -> tuple:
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


#: The smallest median altitude lost a validation score counts (ft): a median at or below it
#: (an aircraft that recovers without losing height, or climbs) scores as this.
ALTITUDE_FLOOR_FT: float = 1.0


def altitude_score(medians: list) -> float:
    """Minus the mean of ln(median altitude lost, ft) over the validation's groups, each median
    floored at :data:`ALTITUDE_FLOOR_FT` (a median climb scores as the floor, where its log
    is undefined); ``-inf`` when any group has no median (none of it recovered)."""
    if any(m is None or math.isnan(m) for m in medians):
        return -math.inf
    return -sum(math.log(max(float(m), ALTITUDE_FLOOR_FT)) for m in medians) / len(medians)


def smoothness_penalty(total_variation: float, weight: float, allowance: float) -> float:
    """What chatter costs a validation score: ``weight * max(0, ln(total_variation /
    allowance))``, the 90th percentile of the validation flights' surface total variation
    (rad) against the ``allowance`` that costs nothing. In the units of the score (ln ft), so
    with weight 0.25 a policy twice as jerky as the allowance must lose 16 % less altitude
    to be kept (2**0.25 = 1.19). 0 with weight 0; infinite for a non-finite total variation."""
    if weight <= 0:
        return 0.0
    if not math.isfinite(total_variation):  # NaN too: never kept over a measured policy
        return math.inf
    if total_variation <= allowance:
        return 0.0
    return weight * math.log(total_variation / allowance)


def base_hold(cfg) -> float:
    """``env.hold_seconds``: the pro-spin hold before handover (the figures' time offset)."""
    return float(cfg.env.get("hold_seconds", 30.0))
