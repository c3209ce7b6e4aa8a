"""``python -m harv_torchrl.bench simulate``: ``harv evaluate``'s seed spin (one aircraft,
:func:`~harv_torchrl.evaluation.scenarios.seed_env`) flown by each controller twice in one
run, through ``env.step`` (``simulate(..., fast=False)``) and on the single-aircraft fast
path (the default for one aircraft), on one CPU thread: wall seconds, control steps per
second, and the altitude lost each way (the two paths' figures should agree). Both paths
are warmed up first (a 1 s flight each: imports, Numba's cache load)."""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import torch

from .common import cpu_model

DEFAULT_CONTROLLERS = "neutral,pare,smc,rl=docs/policies/generalist"


def bench_simulate(controllers: list[str], seconds: float, threads: int = 1) -> dict:
    from ..controllers import make_controller
    from ..evaluation.scenarios import control_period_of, seed_env
    from ..evaluation.simulate import simulate

    torch.set_num_threads(threads)
    for fast in (False, True):  # warm-up: imports, first-call dispatch, Numba's cache load
        simulate(seed_env(seconds=1.0), make_controller("neutral"), fast=fast)
    rows = []
    for spec in controllers:
        row: dict = {"controller": spec}
        for name, fast in (("env_step", False), ("fast", True)):
            ctrl = make_controller(spec)  # a fresh controller: no state carried across runs
            env = seed_env(seconds=seconds, control_period=control_period_of(ctrl))
            t0 = time.perf_counter()
            rec = simulate(env, ctrl, fast=fast)
            wall = time.perf_counter() - t0
            steps = rec.t.numel() - 1
            lost = float(rec.metrics()["altitude_lost_ft"][0])
            row[name] = {
                "wall_s": wall,
                "steps": steps,
                "steps_per_s": steps / wall,
                "altitude_lost_ft": None if math.isnan(lost) else lost,
            }
        row["speedup"] = row["env_step"]["wall_s"] / row["fast"]["wall_s"]
        rows.append(row)
    return {"cpu": cpu_model(), "threads": threads, "seconds": seconds, "rows": rows}


def render_simulate(result: dict) -> str:
    lines = [
        f"seed spin, {result['seconds']:g} s of flight, one aircraft, {result['cpu']}, "
        f"{result['threads']} thread(s)",
        "",
        "| controller | steps | env.step s | fast path s | speedup | fast steps/s "
        "| altitude lost ft (env.step / fast) |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for r in result["rows"]:
        a, b = r["env_step"], r["fast"]
        lost = " / ".join(
            "-" if v["altitude_lost_ft"] is None else f"{v['altitude_lost_ft']:,.2f}"
            for v in (a, b)
        )
        lines.append(
            f"| {r['controller']} | {b['steps']} | {a['wall_s']:.2f} | {b['wall_s']:.2f} "
            f"| {r['speedup']:.1f}x | {b['steps_per_s']:,.0f} | {lost} |"
        )
    return "\n".join(lines)


def run_simulate(args: argparse.Namespace) -> None:
    if args.threads < 1:
        raise SystemExit(f"error: --threads must be >= 1, got {args.threads}")
    if not 0 < args.seconds <= 600:
        raise SystemExit(f"error: --seconds must be in (0, 600], got {args.seconds}")
    specs = [s for s in args.controllers.split(",") if s]
    if not specs:
        raise SystemExit("error: --controllers is empty; e.g. --controllers pare,smc")
    from ..controllers import make_controller
    from ..policies.checkpoint import CheckpointError

    for spec in specs:  # every name and path checked before any flight
        try:
            make_controller(spec)
        except (ValueError, CheckpointError) as err:
            raise SystemExit(f"error: {err}") from None
    result = bench_simulate(specs, args.seconds, args.threads)
    print(render_simulate(result))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")


def add_simulate_parser(sub) -> None:
    p = sub.add_parser(
        "simulate", help="harv evaluate's seed spin per controller: env.step vs the fast path"
    )
    p.add_argument(
        "--controllers", default=DEFAULT_CONTROLLERS, help="comma list, as harv evaluate"
    )
    p.add_argument("--seconds", type=float, default=90.0, help="flight after handover, s")
    p.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    p.add_argument("--json", type=Path, help="also write the results here")
    p.set_defaults(func=run_simulate)
