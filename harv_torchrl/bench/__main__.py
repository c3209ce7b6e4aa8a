"""Throughput benchmarks: ``python -m harv_torchrl.bench {plant,env,ppo,all,export}``.

- ``plant``: the bare batched plant (derivatives and RK4 steps per second).
- ``env``: ``HarvSpinEnv`` aircraft control steps per second for N aircraft, eager and with the
  compiled plant, next to the Gymnasium twin and the NumPy single-aircraft baseline
  (:mod:`~harv_torchrl.bench.numpy_harv`, what the paper's setup would have been).
- ``ppo``: end-to-end PPO frames per second of ``train.py``'s pipeline vs Stable-Baselines3 PPO on
  the Gym twin (same network and comparable hyperparameters), the wall-clock time each takes to
  reach the first policy that recovers from the seed spin, peak memory, and a profile of where a
  collection step goes.
- ``all``: ``env`` and ``ppo`` in one run, one report (``--plot`` draws steps/s vs N).
- ``export``: one control step's latency at batch 1, eager vs TorchScript vs ONNX Runtime.
- ``simulate``: ``harv evaluate``'s seed spin per controller, through ``env.step`` and on the
  single-aircraft fast path, with the altitude lost each way.
- ``report FILE``: print a ``--json`` result again (e.g. as ``--markdown``).

Every measured cell runs in a fresh process (``_cell``), so peak memory and compile caches are
that cell's own; all figures of one report come from the same run on the same machine.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .common import CellTimeout, machine, run_cell, sizes_arg
from .report import plot, render


def _log(msg: str) -> None:
    print(f"[bench] {msg}", file=sys.stderr, flush=True)


# ----------------------------------------------------------------------------- measure
def measure_env(args) -> list[dict]:
    common = dict(
        threads=args.threads,
        device=args.device,
        seconds=args.seconds,
        control_period=args.control_period,
        gamma=args.gamma,
    )
    _log("NumPy baseline")
    rows = [run_cell("numpy", common)]
    _log("gym twin")
    rows.append(run_cell("gym", common))
    for n in args.sizes:
        for compiled in (False, True) if not args.no_compile else (False,):
            _log(f"env N={n} {'compiled' if compiled else 'eager'}")
            rows.append(run_cell("env", common | dict(n=n, compiled=compiled)))
    return rows


def measure_ppo(args) -> dict:
    common = dict(
        threads=args.threads,
        device=args.device,
        overrides=list(args.override),
        n_steps=args.sb3_n_steps,
    )
    out: dict = {}
    _log(f"ppo ours: {args.iterations} batches")
    out["ours"] = run_cell("ours", common | dict(mode="fps", iterations=args.iterations))
    _log(f"ppo sb3: {args.sb3_iterations} rollouts of {args.sb3_n_steps} steps")
    out["sb3"] = run_cell("sb3", common | dict(mode="fps", iterations=args.sb3_iterations))
    _log(f"ppo sb3 on the NumPy env: {args.sb3_iterations} rollouts of {args.sb3_n_steps} steps")
    out["sb3_numpy"] = run_cell(
        "sb3", common | dict(mode="fps", iterations=args.sb3_iterations, env="numpy")
    )
    _log("profile of a collection step")
    out["profile"] = run_cell("profile", common | dict(seconds=args.seconds))
    if args.budget > 0:
        for name, every in (("ours", args.eval_every), ("sb3", 1)):
            _log(f"first recovering policy, {name}, budget {args.budget:.0f} s")
            try:
                res = run_cell(
                    name, common | dict(mode="first", eval_every=every), timeout=args.budget
                )
            except CellTimeout as stop:
                res = dict(
                    stop.partial or {}, recovered=False, timed_out=True, budget_s=args.budget
                )
            out[f"first_{name}"] = res
    return out


# ----------------------------------------------------------------------------- cli
def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--threads", type=int, default=1, help="torch intra-op threads per cell")
    p.add_argument("--device", default="cpu", help="cpu | cuda[:i]")
    p.add_argument("--json", type=Path, help="also write the results here")
    p.add_argument("--markdown", action="store_true", help="print markdown tables")


def _add_seconds(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seconds", type=float, default=2.0, help="min measuring time per cell")


def _add_env(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sizes", type=sizes_arg, default=[1, 64, 1024, 4096, 16384])
    p.add_argument("--no-compile", action="store_true", help="eager rows only")
    p.add_argument(
        "--control-period",
        type=float,
        default=0.1,
        help="s per env step (conf/env/spin.yaml's default)",
    )
    p.add_argument("--gamma", type=float, default=0.995, help="the shaping discount")
    p.add_argument("--plot", type=Path, help="write a PNG of steps/s vs N")


def _add_ppo(p: argparse.ArgumentParser) -> None:
    p.add_argument("--iterations", type=int, default=6, help="train.py batches to time")
    p.add_argument(
        "--sb3-iterations",
        type=int,
        default=3,
        help="SB3 rollouts to time (the first is left out, as train.py's first batch)",
    )
    p.add_argument(
        "--budget",
        type=float,
        default=900.0,
        help="wall-clock seconds each pipeline gets to reach a recovering policy "
        "(0 skips that measurement)",
    )
    p.add_argument(
        "--eval-every",
        type=int,
        default=3,
        help="train.py batches between evaluations in the time-to-policy run",
    )
    p.add_argument(
        "--override",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="Hydra overrides for train.py's side (e.g. env.num_envs=4096)",
    )
    p.add_argument(
        "--sb3-n-steps",
        type=int,
        default=2048,
        help="SB3 steps per rollout (minibatch = 1/8 of it, as train.py's 8)",
    )


def build_parser() -> argparse.ArgumentParser:
    from .export import add_export_parser
    from .plant import add_plant_parser
    from .simulate import add_simulate_parser

    parser = argparse.ArgumentParser(
        prog="python -m harv_torchrl.bench",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    add_plant_parser(sub)
    add_export_parser(sub)
    add_simulate_parser(sub)
    for name, helptext, adders in (
        ("env", "HarvSpinEnv vs the Gym twin, steps per second", (_add_seconds, _add_env)),
        (
            "ppo",
            "train.py's PPO vs SB3: frames/s, time to a recovering policy",
            (_add_seconds, _add_ppo),
        ),
        ("all", "env and ppo in one report", (_add_seconds, _add_env, _add_ppo)),
    ):
        p = sub.add_parser(name, help=helptext)
        _add_common(p)
        for add in adders:
            add(p)
    rep = sub.add_parser("report", help="print a saved --json result again")
    rep.add_argument("path", type=Path)
    rep.add_argument("--markdown", action="store_true", help="print markdown tables")
    rep.add_argument("--plot", type=Path, help="write a PNG of steps/s vs N")
    cell = sub.add_parser("_cell", help=argparse.SUPPRESS)
    cell.add_argument("kind", choices=("env", "gym", "numpy", "ours", "sb3", "profile"))
    cell.add_argument("spec")
    return parser


def run_cell_here(kind: str, spec: str) -> None:
    from . import envs, ppo

    fn = {
        "env": envs.env_cell,
        "gym": envs.gym_cell,
        "ours": ppo.ours_cell,
        "sb3": ppo.sb3_cell,
        "profile": ppo.profile_cell,
        "numpy": envs.numpy_cell,
    }[kind]
    fn(json.loads(spec))


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    if args.command == "_cell":
        run_cell_here(args.kind, args.spec)
        return
    if args.command in ("plant", "export", "simulate"):
        args.func(args)
        return
    if args.command == "report":
        try:
            result = json.loads(args.path.read_text())
        except (OSError, json.JSONDecodeError) as err:
            raise SystemExit(
                f"error: cannot read a benchmark result from {args.path}: {err}"
            ) from None
        print(render(result, args.markdown))
        if args.plot and "env" in result:
            plot(result["env"], args.plot)
        return
    import torch

    if args.device.startswith("cuda") and not torch.cuda.is_available():
        raise SystemExit("error: --device cuda requested but CUDA is not available")
    if args.threads < 1:
        raise SystemExit(f"error: --threads must be >= 1, got {args.threads}")
    t0 = time.perf_counter()
    result: dict = dict(
        machine=machine(args.threads, args.device),
        control_period=getattr(args, "control_period", 0.1),
    )
    if args.command in ("env", "all"):
        result["env"] = measure_env(args)
    if args.command in ("ppo", "all"):
        result["ppo"] = measure_ppo(args)
    result["total_s"] = time.perf_counter() - t0
    print(render(result, args.markdown))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    if getattr(args, "plot", None) and "env" in result:
        plot(result["env"], args.plot)
        print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
