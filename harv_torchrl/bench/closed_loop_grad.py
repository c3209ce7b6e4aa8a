"""Can the plant's gradient fine-tune a trained policy on the bound's own objective?

``python -m harv_torchrl.bench.closed_loop_grad [--policy DIR] [-n 64] [--window 30]``.

``harv optimal`` lowers the altitude lost by differentiating
:func:`~harv_torchrl.analysis.optimal.objective` (the altitude lost at a fixed recovery knot
``K`` plus a penalty on the recovered condition over ``K .. K + hold``) with respect to an
open-loop surface history. This bench differentiates the same objective with respect to a
*policy's weights*, through the closed loop (the policy in the env), and asks whether a step
along the gradient lowers it:

1. ``n`` handovers of the policy's own training distribution (its ``config.yaml`` env, a
   generator seed apart from training's and the benchmark's), flown without gradient in the
   env at ``--dt`` (0.1 s: one RK4 step a control period, as the optimiser's knots) to find
   each aircraft's recovery knot ``K``;
2. the same handovers flown again with gradient, the state detached ``--window`` control
   steps before each aircraft's ``K`` (0: the whole flight), and the objective at that ``K``
   (margin ``--margin``) differentiated with respect to the actor;
   (``--soft``: :func:`soft_first_passage`, a surrogate without a fixed knot, instead);
3. the weights moved by ``eps * |theta| * (-g / |g|)`` for each ``--eps`` and the same
   handovers flown once more: the objective, the median altitude lost at ``K`` and the share of
   aircraft that still meet the condition there; and flown the whole ``seconds`` once more:
   the share the env's latch still recovers and the median per-aircraft ratio of the altitude
   lost it measures to step 0's (the benchmark's metric).

Prints a table (and, with ``--json``, writes it). The result is in docs/experiments.md
("Analytic fine-tuning through the closed loop").
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import torch

from ..training.finetune import SEED_OFFSET  # harv finetune's handovers, step 0 of seed 0


def soft_first_passage(
    y: torch.Tensor, target: torch.Tensor, upto: torch.Tensor, *, tau: float = 0.2
) -> torch.Tensor:
    """A surrogate without a fixed knot, per aircraft (thousands of ft): the altitude lost
    over the samples before ``upto`` weighted by a soft "not yet in the condition for good":
    the running maximum, from the end backwards, of ``sigmoid((max recovery error - 1) /
    tau)`` (its gradient goes to the sample that sets the maximum)."""
    from ..dynamics.state import OUTPUTS
    from ..envs.terms import recovery_errors

    out = torch.sigmoid((recovery_errors(y, target).amax(-1) - 1.0) / tau)
    later = torch.flip(torch.cummax(torch.flip(out, [1]), 1).values, [1])
    h = y[..., OUTPUTS.index("h")]
    k = torch.arange(h.shape[1] - 1, device=y.device)
    inside = k[None, :] < upto[:, None]
    return (later[:, :-1] * (h[:, :-1] - h[:, 1:]) / 1000.0 * inside).sum(1)


def measure(
    policy_path: str,
    *,
    n: int = 64,
    seconds: float = 60.0,
    dt: float = 0.1,
    window: int = 30,
    margin: float = 0.8,
    penalty: float = 1.0,
    eps: tuple[float, ...] = (0.0, 1e-4, 4e-4, 1e-3, 4e-3, -1e-3),
    seed: int = 0,
    env_overrides: dict | None = None,
    soft: bool = False,
) -> dict:
    """The module docstring's three steps; ``env_overrides`` replace entries of the policy's
    env config (e.g. smaller banks in a test). With ``soft`` the objective is
    :func:`soft_first_passage` instead of the optimiser's. Returns the table and what it was
    measured on."""
    from ..analysis.optimal import OptimalConfig, objective
    from ..envs.config import env_from_config
    from ..envs.terms import RecoveryCriteria
    from ..policies.policy_io import check_position_policy, load_policy
    from ..training.finetune import fly, latch, paired, weight_gradient

    policy, info = load_policy(policy_path)
    check_position_policy(info, "bench.closed_loop_grad")
    env_cfg = dict(info["env_cfg"] or {}) | dict(env_overrides or {})
    period = float(env_cfg.get("control_period", 0.1))
    hold = round(RecoveryCriteria().hold_s / period)

    flights = env_from_config(
        env_cfg, seed=0, num_envs=n, compile_plant=False, stagger_start=False, dt=dt
    )

    def env():  # the same handovers and airframes for every flight
        flights.set_seed(SEED_OFFSET + seed)
        return flights

    t0 = time.perf_counter()

    def whole():  # the env's own recovery, not the objective's: what a benchmark measures
        return latch(fly(env(), policy, round(seconds / period), grad=False)[1])

    rec, lost0, t_rec = whole()
    K = (t_rec / period).round().long()
    use = rec & (K > window)
    if not bool(use.any()):
        raise ValueError(f"none of the {n} aircraft recovered later than the window")
    K = torch.where(use, K, torch.ones_like(K))
    steps = int(K[use].max()) + hold + 1
    cfg = OptimalConfig(margin=margin)
    cut = (K - window).clamp(min=0) if window > 0 else None

    def loss(grad: bool):
        y, end = fly(env(), policy, steps, grad=grad, cut=cut, bounded=False)
        value, lost, met = objective(y, end["target"].double(), K, hold, penalty, cfg)
        if soft:
            value = soft_first_passage(y, end["target"].double(), K + hold)
        return value[use].mean(), lost[use], met[use]

    params = [p for p in policy.parameters() if p.requires_grad]
    value, _, _ = loss(True)
    grads, g_norm, p_norm = weight_gradient(value, params)
    if not math.isfinite(g_norm) or g_norm == 0:
        raise ValueError(f"the gradient is not usable: norm {g_norm}")
    base = [p.detach().clone() for p in params]
    rows = []
    for e in eps:
        with torch.no_grad():
            for p, b, g in zip(params, base, grads):
                p.copy_(b - e * p_norm * g / g_norm)
        v, lost, met = loss(False)
        now, alt, _ = whole()
        _, ratio = paired(use, lost0, now, alt, empty=math.nan)
        rows.append(
            {
                "eps": e,
                "objective": float(v),
                "altitude_lost_p50_ft": float(lost.median()),
                "met": float(met.float().mean()),
                # the whole flight again: of the aircraft used, the share the env's latch
                # still recovers, and the median per-aircraft ratio of its altitude lost
                "recovered": float(now[use].float().mean()),
                "latch_ratio_p50": ratio,
            }
        )
    with torch.no_grad():
        for p, b in zip(params, base):
            p.copy_(b)
    return {
        "policy": str(policy_path),
        "aircraft": n,
        "used": int(use.sum()),
        "objective": float(value),
        "grad_norm": g_norm,
        "param_norm": p_norm,
        "window": window,
        "dt": dt,
        "seconds": time.perf_counter() - t0,
        "rows": rows,
    }


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policy", default="docs/policies/smooth/seed0")
    p.add_argument("-n", type=int, default=64)
    p.add_argument("--window", type=int, default=30, help="control steps before K; 0: all")
    p.add_argument("--dt", type=float, default=0.1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--soft", action="store_true", help="the soft first-passage objective")
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args(argv)
    torch.set_num_threads(a.threads)
    out = measure(a.policy, n=a.n, window=a.window, dt=a.dt, seed=a.seed, soft=a.soft)
    print(
        f"{out['used']} of {out['aircraft']} aircraft recovered; objective {out['objective']:.4f},"
        f" |g| {out['grad_norm']:.3g}, |theta| {out['param_norm']:.3g}, {out['seconds']:.0f} s"
    )
    print(
        f"{'step (x |theta|)':>17} {'objective':>10} {'ft p50 at K':>12} {'meet at K':>10} "
        f"{'recovered':>10} {'latch ft / step 0':>18}"
    )
    for r in out["rows"]:
        print(
            f"{r['eps']:>17.0e} {r['objective']:>10.4f} {r['altitude_lost_p50_ft']:>12.0f} "
            f"{r['met']:>10.2f} {r['recovered']:>10.2f} {r['latch_ratio_p50']:>18.3f}"
        )
    if a.json is not None:
        a.json.write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
