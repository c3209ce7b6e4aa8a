"""Fine-tuning a trained policy by the plant's gradient, judged by the env's own recovery.

``harv finetune POLICY --out DIR`` (:func:`finetune`). The bound's objective
(:func:`~harv_torchrl.analysis.optimal.objective`: the altitude lost at a fixed recovery knot
``K`` plus a penalty on the recovered condition over ``K .. K + hold``) is differentiated with
respect to the policy's weights, through the policy flying the env. A step along that gradient
shifts recovery knots, so the objective itself cannot judge it
(docs/experiments.md, "Analytic fine-tuning through the closed loop"); the env's latch can.
Each step:

1. ``aircraft`` fresh handovers of the policy's own training distribution (its env config;
   generator seeds :data:`SEED_OFFSET` + ``seed`` * 10,000 + step, apart from training's, the
   demonstrations' and the benchmark's), flown without gradient for ``seconds`` in the env
   with an RK4 step of ``dt`` (0.02 s: within 0.3 % of the env's own 0.01 s at the median
   aircraft, at about half its cost; one 0.1 s step a control period, the optimiser's knots, is
   9 % off, more than a step gains: :mod:`~harv_torchrl.bench.integration_step`): each
   aircraft's recovery knot ``K`` and altitude lost, by the env's latch;
2. the same handovers flown again with gradient up to ``max K + hold``, and the objective at
   those ``K`` (recovered aircraft only, margin 0.8), plus ``smoothness`` times the
   surfaces' total variation up to ``K + hold`` (:data:`SMOOTHNESS`), differentiated, the
   state detached ``window`` control steps before each ``K`` (0: the whole flight);
3. the weights moved by each of ``steps_of`` times their norm along ``-g / |g|`` and the
   handovers flown whole again: the step kept is the one that loses no recovery and lowers
   the median per-aircraft ratio of the altitude lost most; none if none does, or if the
   gradient is not finite;
4. with ``confirm`` (the default), that step flown on ``aircraft`` other handovers
   (:data:`CONFIRM_OFFSET`), with and without it: it is kept only if it loses no recovery
   and lowers the median ratio there too (a step chosen on one draw can be that draw's
   noise);
5. with ``validate`` (the default), the step flown on the source run's validation split
   (:meth:`~harv_torchrl.training.periodic_eval.PeriodicEval.validation`: the split and the
   score ``best_policy.pt`` was chosen by; nominal airframes, alpha_d 0.3 rad): kept only if
   it recovers no fewer and scores no lower. The training handovers fly perturbed,
   rate-limited airframes to random targets; a step good for them can cost a third more
   altitude on the nominal spins (docs/experiments.md).

A line search on the benchmark's own metric, on training draws only. Writes ``DIR/policy.pt``
(the policy file format, loadable by ``rl=DIR``), the source's ``config.yaml`` and
``finetune.json`` (every step's figures), atomically after every step. Deterministic for a
seed.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path

import torch

from ..outputs import check_output_dir, write_atomic

#: Generator-seed offset of the fine-tuning handovers.
SEED_OFFSET = 8_000_000
#: Generator-seed offset (from a step's own) of the handovers that confirm a step; also the
#: most steps a run takes, so that no step's handovers are another's confirming ones.
CONFIRM_OFFSET = 5_000
#: The largest ``seed``: the handovers of every seed lie in ``SEED_OFFSET`` ..
#: ``SEED_OFFSET + 10_000 * (MAX_SEED + 1)``, apart from every other set's
#: (docs/evaluation.md, "Training, validation and evaluation never share draws").
MAX_SEED = 9_999
#: The step sizes tried each step, as shares of the weights' norm (the closed loop allows
#: about 1e-3 before recoveries are lost).
STEPS_OF: tuple[float, ...] = (2.5e-4, 5e-4, 1e-3)


#: Weight of the surfaces' total variation in the differentiated objective, 1,000 ft a rad
#: (the objective's altitude is in 1,000 ft): a step that adds 10 rad of chatter up to an
#: aircraft's recovery must save it 500 ft.
SMOOTHNESS: float = 0.05

#: Cap on each aircraft's gradient norm with respect to one step's state or action.
ROW_CAP: float = 100.0


def _bounded(g: torch.Tensor) -> torch.Tensor:
    g = g.nan_to_num(0.0, 0.0, 0.0)
    norm = g.norm(dim=-1, keepdim=True)
    return g * (ROW_CAP / norm.clamp_min(1e-30)).clamp(max=1.0)


def _finite_grad(t: torch.Tensor) -> torch.Tensor:
    """``t``, whose gradient on the way back has its non-finite entries zeroed and each
    aircraft's norm capped at :data:`ROW_CAP`: one aircraft's singular or chaotic stretch
    (its sensitivities grow by decades over a spin) does not decide every weight's step."""
    if t.requires_grad:
        t.register_hook(_bounded)
    return t


def fly(
    env,
    policy,
    steps: int,
    *,
    grad: bool,
    cut: torch.Tensor | None = None,
    bounded: bool = True,
    surfaces: list | None = None,
):
    """Fly ``policy`` ``steps`` control periods from a reset of ``env``: the outputs ``(N,
    steps + 1, 13)`` (float64) and the last state. With ``cut``, each aircraft's state is
    detached at its step ``cut``; an aircraft whose episode ended sees a zero observation from
    then on (its non-finite states never reach the weights). With ``grad`` and ``bounded``,
    the gradient of every step's state and action is bounded per aircraft
    (:func:`_finite_grad`), as the optimiser bounds each row's. A ``surfaces`` list gets
    the surface positions ``(N, 3)`` at every sample, the reset's first (after the ``cut``)."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from ..dynamics.state import OUTPUTS

    ys = []
    td = env.reset()
    alive = torch.ones(env.num_envs, dtype=torch.bool)
    with torch.set_grad_enabled(grad), set_exploration_type(ExplorationType.DETERMINISTIC):
        for k in range(steps + 1):
            if cut is not None:
                here = (cut == k)[:, None]
                for key in ("plant_state", "surfaces"):
                    td.set(key, torch.where(here, td[key].detach(), td[key]))
            if surfaces is not None:
                surfaces.append(td["surfaces"])
            obs = td["observation"]
            ok = alive & torch.isfinite(obs).all(-1)
            td.set("observation", torch.where(ok[:, None], obs, torch.zeros_like(obs)))
            td = policy(td)
            ys.append(torch.cat([td["flight", name] for name in OUTPUTS], -1))
            if k == steps:
                break
            if grad and bounded:
                td.set("action", _finite_grad(td["action"]))
            td = env.step(td)["next"]
            if grad and bounded:
                for key in ("plant_state", "surfaces"):
                    td.set(key, _finite_grad(td[key]))
            alive = alive & ~td["done"].squeeze(-1)
    return torch.stack(ys, 1).double(), td


def surface_variation(
    surfaces: list, upto: torch.Tensor, start: torch.Tensor | None = None
) -> torch.Tensor:
    """Per aircraft, the surfaces' total variation (rad) from sample ``start`` (0 if None)
    to sample ``upto``: ``sum_k |u_k+1 - u_k|`` over the three surfaces, as
    ``Record.metrics()`` counts it, of the samples ``fly`` lists (sample 0: the reset's)."""
    u = torch.stack(surfaces, 1).double()  # (N, T, 3)
    step = (u[:, 1:] - u[:, :-1]).abs().sum(-1)  # (N, T - 1): step k from sample k to k + 1
    k = torch.arange(step.shape[1], device=step.device)[None, :]
    inside = k < upto[:, None]
    if start is not None:
        inside = inside & (k >= start[:, None])
    return (step * inside).sum(1)


def latch(end) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(recovered, altitude lost ft, time to recover s)`` ``(N,)`` by the env's latch, from a
    flight's last state."""
    rec = end["recovered"].squeeze(-1)
    lost = end["altitude_lost"].squeeze(-1).double()
    return rec, lost, end["time_to_recover"].squeeze(-1)


def paired(
    rec0: torch.Tensor, lost0: torch.Tensor, rec: torch.Tensor, lost: torch.Tensor, empty=1.0
) -> tuple[int, float]:
    """A flight against a reference flight of the same aircraft: how many of ``rec0``'s
    recoveries it lost, and the median per-aircraft ratio of the altitude lost over the
    aircraft both recovered (``empty`` where there is none)."""
    both = rec0 & rec
    ratio = float((lost[both] / lost0[both]).median()) if bool(both.any()) else empty
    return int((rec0 & ~rec).sum()), ratio


def weight_gradient(value: torch.Tensor, params: list) -> tuple[list, float, float]:
    """``(grads, |g|, |theta|)`` of a scalar ``value`` with respect to ``params`` (zeros for
    an unused one, as the deterministic action leaves the std)."""
    grads = torch.autograd.grad(value, params, allow_unused=True)
    grads = [torch.zeros_like(p) if g is None else g for g, p in zip(grads, params)]
    g_norm = float(torch.sqrt(sum((g.double() ** 2).sum() for g in grads)))
    p_norm = float(torch.sqrt(sum((p.detach().double() ** 2).sum() for p in params)))
    return grads, g_norm, p_norm


def finetune(
    policy_path: str | Path,
    out: str | Path,
    *,
    steps: int = 20,
    aircraft: int = 64,
    seconds: float = 60.0,
    dt: float = 0.02,
    window: int = 0,
    steps_of: tuple[float, ...] = STEPS_OF,
    seed: int = 0,
    confirm: bool = True,
    smoothness: float = SMOOTHNESS,
    validate: bool = True,
    validation: dict | None = None,
    env_overrides: dict | None = None,
    log: Callable[[str], None] = print,
) -> list[dict]:
    """The module docstring's loop; returns the per-step records written to
    ``finetune.json``. ``env_overrides`` replace entries of the policy's env config (e.g.
    smaller banks in a test), ``validation`` entries of the source's ``eval.validation``
    (e.g. fewer flights in a test). Raises ``ValueError`` for a bad argument, before any
    work."""
    from ..analysis.optimal import OptimalConfig, objective
    from ..envs.config import env_from_config
    from ..envs.terms import RecoveryCriteria
    from ..policies import checkpoint as ckpt
    from ..policies.policy_io import check_position_policy, load_policy

    if not 1 <= steps <= CONFIRM_OFFSET or not 1 <= aircraft <= 4096:
        raise ValueError(
            f"steps must be in [1, {CONFIRM_OFFSET}] and aircraft in [1, 4096], got "
            f"{steps}, {aircraft}"
        )
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f"seed must be in [0, {MAX_SEED}], got {seed}")
    if not 0 < seconds <= 600 or not 0 < dt <= 0.1 or window < 0:
        raise ValueError(
            f"seconds must be in (0, 600], dt in (0, 0.1], window >= 0; got "
            f"{seconds}, {dt}, {window}"
        )
    if not 0 <= smoothness <= 10:
        raise ValueError(f"smoothness must be in [0, 10] (1,000 ft a rad), got {smoothness}")
    if not steps_of or not all(0 < s < 0.1 for s in steps_of):
        raise ValueError(
            f"steps_of must be shares of the weights' norm in (0, 0.1), got {list(steps_of)}"
        )
    policy, info = load_policy(policy_path)
    check_position_policy(info, "harv finetune")
    source = Path(info["file"])
    record = ckpt.load(source)
    env_cfg = dict(info["env_cfg"] or {})
    if env_cfg.get("throttle"):
        raise ValueError(
            f"{str(source)!r} flies the throttle; fine-tuning is for surface-only policies"
        )
    env_cfg |= dict(env_overrides or {})
    period = float(env_cfg.get("control_period", 0.1))
    if abs(period / dt - round(period / dt)) > 1e-6:
        raise ValueError(f"dt={dt} must divide the policy's control period, {period} s")
    config = source.with_name("config.yaml")
    validation_split = (
        _validation_split(config, policy, dict(validation or {}), out) if validate else None
    )
    out = check_output_dir(out)
    hold = round(RecoveryCriteria().hold_s / period)
    n_steps = round(seconds / period)
    flights = env_from_config(
        env_cfg, seed=0, num_envs=aircraft, compile_plant=False, stagger_start=False, dt=dt
    )
    params = [p for p in policy.parameters() if p.requires_grad]
    cfg = OptimalConfig(margin=0.8)
    history: list[dict] = []
    valid = validation_split() if validation_split else None
    start = valid
    for step in range(steps):
        t0 = time.perf_counter()
        handovers = SEED_OFFSET + 10_000 * seed + step

        def env(seed_=handovers):  # the same handovers and airframes for every flight
            flights.set_seed(seed_)
            return flights

        rec0, lost0, t_rec = latch(fly(env(), policy, n_steps, grad=False)[1])
        K = (t_rec / period).round().long()
        use = rec0 & (K > max(window, 1))
        entry = {
            "step": step,
            "recovered": int(rec0.sum()),
            "altitude_lost_p50_ft": float(lost0[rec0].median()) if bool(rec0.any()) else None,
            "grad_norm": math.nan,
            "tried": {},
            "kept": 0.0,
            "ratio_p50": 1.0,
        }
        if bool(use.any()):
            K = torch.where(use, K, torch.ones_like(K))
            cut = (K - window).clamp(min=0) if window > 0 else None
            moved: list = []
            y, end = fly(
                env(), policy, int(K[use].max()) + hold + 1, grad=True, cut=cut, surfaces=moved
            )
            value, _, _ = objective(y, end["target"].double(), K, hold, 1.0, cfg)
            if smoothness:  # the chatter a step would add, from the cut to K + hold
                value = value + smoothness * surface_variation(moved, K + hold, cut)
            grads, g_norm, p_norm = weight_gradient(value[use].mean(), params)
            entry["grad_norm"] = g_norm
            base = [p.detach().clone() for p in params]
            best, kept = 1.0, 0.0
            if math.isfinite(g_norm) and g_norm > 0:
                for share in steps_of:
                    _move(params, base, grads, share * p_norm / g_norm)
                    rec, lost, _ = latch(fly(env(), policy, n_steps, grad=False)[1])
                    lost_any, ratio = paired(rec0, lost0, rec, lost)
                    entry["tried"][f"{share:g}"] = {
                        "lost": lost_any,
                        "ratio_p50": ratio,
                        "recovered": int(rec.sum()),
                    }
                    if lost_any == 0 and ratio < best:
                        best, kept = ratio, share
            if kept and confirm:  # the same step on other handovers, before it is kept
                others = CONFIRM_OFFSET + handovers
                _move(params, base, grads, 0.0)
                rec_a, lost_a, _ = latch(fly(env(others), policy, n_steps, grad=False)[1])
                _move(params, base, grads, kept * p_norm / g_norm)
                rec_b, lost_b, _ = latch(fly(env(others), policy, n_steps, grad=False)[1])
                lost_b, again = paired(rec_a, lost_a, rec_b, lost_b)
                entry["confirm"] = {"lost": lost_b, "ratio_p50": again}
                if entry["confirm"]["lost"] or not again < 1.0:
                    kept, best = 0.0, 1.0
            if kept and validation_split:  # and on the validation split, as the run chose
                _move(params, base, grads, kept * p_norm / g_norm)
                now = entry["validation"] = validation_split()
                if _rank(now) < _rank(valid):  # the order best_policy.pt was chosen in
                    kept, best = 0.0, 1.0
                else:
                    valid = now
            _move(params, base, grads, kept * p_norm / g_norm if kept else 0.0)
            entry["kept"], entry["ratio_p50"] = kept, best
        entry["seconds"] = time.perf_counter() - t0
        history.append(entry)
        record["actor"] = {k: v.detach().clone() for k, v in policy[1].state_dict().items()}
        ckpt.atomic_save(record, out / "policy.pt")
        if config.is_file() and config.resolve() != (out / "config.yaml").resolve():
            write_atomic(out / "config.yaml", config.read_bytes())
        summary = {
            "source": str(source),
            "seed": seed,
            "aircraft": aircraft,
            "dt": dt,
            "window": window,
            "smoothness": smoothness,
            "steps_of": list(steps_of),
            "validation": {"source": start, "now": valid} if start else None,
            "steps": history,
        }
        write_atomic(out / "finetune.json", json.dumps(summary, indent=2))
        log(
            f"step {step}: {entry['recovered']}/{aircraft} recovered, "
            f"|g| {entry['grad_norm']:.3g}, kept {entry['kept']:g} "
            f"(median altitude x{entry['ratio_p50']:.4f}), {entry['seconds']:.0f} s"
        )
    return history


def _validation_split(config: Path, policy, overrides: dict, out) -> Callable[[], dict]:
    """The source run's validation flights of ``policy`` (its ``config.yaml``'s
    ``eval.validation``, with ``overrides``), as a function."""
    from omegaconf import OmegaConf

    from .periodic_eval import PeriodicEval

    if not config.is_file():
        raise ValueError(
            f"no config.yaml beside the policy ({str(config)!r}): its validation split is "
            "unknown; give a run directory, or --no-validate"
        )
    cfg = OmegaConf.load(config)
    block = OmegaConf.select(cfg, "eval.validation")
    val = (OmegaConf.to_container(block) if OmegaConf.is_config(block) else {}) | overrides
    if not int(val.get("n", 0) or 0):
        raise ValueError(
            f"{str(config)!r} has no validation split (eval.validation.n is 0 or absent); "
            "pass --no-validate to judge steps on training handovers alone"
        )
    OmegaConf.update(cfg, "eval.validation", val, force_add=True)
    cfg.env.compile_plant = False  # the same flights, without minutes of compiling
    return PeriodicEval(cfg, Path(out), "cpu", policy, None).validation


def _rank(validation: dict) -> tuple:
    """A validation's place in the order ``best_policy.pt`` is chosen by
    (:func:`~harv_torchrl.training.periodic_eval.eval_score`)."""
    from .periodic_eval import eval_score

    return eval_score({f"validation_{k}": v for k, v in validation.items()})


def _move(params, base, grads, scale: float) -> None:
    """Set every weight to ``base - scale * grad``."""
    with torch.no_grad():
        for p, b, g in zip(params, base, grads):
            p.copy_(b - scale * g if scale else b)


__all__ = [
    "CONFIRM_OFFSET",
    "MAX_SEED",
    "ROW_CAP",
    "SEED_OFFSET",
    "SMOOTHNESS",
    "STEPS_OF",
    "finetune",
    "fly",
    "latch",
    "paired",
    "surface_variation",
    "weight_gradient",
]
