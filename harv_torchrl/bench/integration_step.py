"""How far the plant's integration step moves a closed-loop flight.

``python -m harv_torchrl.bench.integration_step [--policy DIR] [-n 64] [--dt 0.01,0.02,0.05,0.1]``.

A policy flies ``n`` handovers of its own training distribution (its ``config.yaml`` env, the
handovers of ``harv finetune``'s first step with ``--seed 0``) for ``seconds``, once for each
RK4 step ``dt`` (the control period stays the policy's). Against the flight at the smallest
``dt`` (the env's own 0.01 s by default), per aircraft recovered by both: the relative error
of the altitude lost by the env's latch and the shift of its recovery time. A step a
fine-tuning or a training run takes on a coarser plant is only worth what this error leaves
(docs/experiments.md, "Analytic fine-tuning through the closed loop").
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from ..training.finetune import SEED_OFFSET  # harv finetune's handovers, step 0 of seed 0


def relative_errors(
    rec0: torch.Tensor, lost0: torch.Tensor, rec: torch.Tensor, lost: torch.Tensor
) -> torch.Tensor:
    """``|lost / lost0 - 1|`` over the aircraft both flights recovered (empty if none)."""
    both = rec0 & rec
    return (lost[both].double() / lost0[both].double() - 1.0).abs()


def measure(
    policy_path: str,
    *,
    n: int = 64,
    seconds: float = 60.0,
    dts: tuple[float, ...] = (0.01, 0.02, 0.05, 0.1),
    seed: int = 0,
    env_overrides: dict | None = None,
) -> dict:
    """One row a ``dt`` (the smallest first: the reference); ``env_overrides`` replace entries
    of the policy's env config (e.g. smaller banks in a test)."""
    from ..envs.config import env_from_config
    from ..policies.policy_io import check_position_policy, load_policy
    from ..training.finetune import fly, latch

    if not dts or not all(0 < d <= 1 for d in dts):
        raise ValueError(f"dt values must be in (0, 1] s, got {list(dts)}")
    policy, info = load_policy(policy_path)
    check_position_policy(info, "bench.integration_step")
    env_cfg = dict(info["env_cfg"] or {}) | dict(env_overrides or {})
    period = float(env_cfg.get("control_period", 0.1))
    rows, ref = [], None
    for dt in sorted(dts):
        env = env_from_config(
            env_cfg, seed=0, num_envs=n, compile_plant=False, stagger_start=False, dt=dt
        )
        env.set_seed(SEED_OFFSET + seed)
        t0 = time.perf_counter()
        rec, lost, t_rec = latch(fly(env, policy, round(seconds / period), grad=False)[1])
        took = time.perf_counter() - t0
        ref = (rec, lost, t_rec) if ref is None else ref
        err = relative_errors(ref[0], ref[1], rec, lost)
        both = ref[0] & rec
        shift = (t_rec[both] - ref[2][both]).abs().double()

        def q(t: torch.Tensor, p: float) -> float | None:
            return float(t.quantile(p)) if t.numel() else None

        rows.append(
            {
                "dt": dt,
                "recovered": int(rec.sum()),
                "altitude_lost_p50_ft": float(lost[rec].median()) if bool(rec.any()) else None,
                "rel_error_p50": q(err, 0.5),
                "rel_error_p90": q(err, 0.9),
                "time_shift_p50_s": q(shift, 0.5),
                "seconds": took,
            }
        )
    return {"policy": str(policy_path), "aircraft": n, "seconds": seconds, "rows": rows}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policy", default="docs/policies/smooth/seed0")
    p.add_argument("-n", type=int, default=64)
    p.add_argument("--dt", default="0.01,0.02,0.05,0.1", help="comma list of RK4 steps, s")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args(argv)
    try:
        dts = tuple(float(v) for v in a.dt.split(","))
    except ValueError:
        p.error(f"--dt must be a comma list of numbers, got {a.dt!r}")
    torch.set_num_threads(a.threads)
    out = measure(a.policy, n=a.n, dts=dts, seed=a.seed)
    print(f"{a.policy}: {out['aircraft']} handovers, {out['seconds']:.0f} s flights")
    print(
        f"{'dt (s)':>7} {'recovered':>10} {'ft p50':>7} {'|rel err| p50':>14} "
        f"{'p90':>7} {'t_rec shift p50 (s)':>20} {'wall (s)':>9}"
    )

    def cell(v, width: int, fmt: str) -> str:
        return f"{'-' if v is None else format(v, fmt):>{width}}"

    for r in out["rows"]:
        print(
            f"{r['dt']:>7g} {r['recovered']:>10} {cell(r['altitude_lost_p50_ft'], 7, '.0f')} "
            f"{cell(r['rel_error_p50'], 14, '.4f')} {cell(r['rel_error_p90'], 7, '.3f')} "
            f"{cell(r['time_shift_p50_s'], 20, '.2f')} {r['seconds']:>9.0f}"
        )
    if a.json:
        a.json.write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
