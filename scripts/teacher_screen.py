"""Screen recovery controllers (a teacher and its gains) before any training, on draws of their own.

``python scripts/teacher_screen.py [SPEC ...] [--seed S] [--departures N] [--spins M] [--robust]``

Each SPEC is a controller name with optional constructor keywords as JSON, e.g. ``smc``,
``'smc:{"spin_rate": 1.6}'``, ``'pare_smc:{"smc": {"spin_rate": 1.6}}'`` (the ``options`` of
``algo.teacher``). The aircraft are drawn as the validation split draws them
(:func:`~harv_torchrl.training.periodic_eval.validation_draws`: departures of the
default configuration's training distribution, and spin handovers, rows 1.. of a spin bank
held pro-spin), but with a seed of their own: ``--seed`` defaults to 500,016, neither the
training banks' 0, the validation split's 500,009 nor the benchmark's draws. Flown 60 s at
alpha_d = 0.3 rad with the ground a failure; ``--robust`` adds the benchmark's robustness
perturbation (+/-20 % airframes, rate-limited surfaces). Prints, per controller, the share
recovered and the median altitude lost (ft) of each group; ``--out FILE`` writes them as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

SEED = 500_016


def parse_spec(text: str) -> tuple[str, dict]:
    name, sep, options = text.partition(":")
    if not sep:
        return name, {}
    try:
        kwargs = json.loads(options)
    except json.JSONDecodeError as err:
        msg = f"controller {text!r}: the options after ':' are not JSON ({err})"
        raise SystemExit(msg) from None
    if not isinstance(kwargs, dict):
        raise SystemExit(f"controller {text!r}: the options must be a JSON object, got {options}")
    return name, kwargs


def draws(n_dep: int, n_spin: int, seed: int):
    """The states and surfaces at handover, departures first, drawn as the validation split
    of the default configuration's training distribution is, with ``seed``."""
    from hydra import compose, initialize_config_dir

    from harv_torchrl import CONF_DIR
    from harv_torchrl.training.periodic_eval import validation_draws

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config")
    return validation_draws(cfg.env, n_dep, n_spin, seed=seed)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("specs", nargs="*", default=["smc", "pare_smc"])
    p.add_argument("--seed", type=int, default=SEED)
    p.add_argument("--departures", type=int, default=128)
    p.add_argument("--spins", type=int, default=16)
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--robust", action="store_true")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    if args.departures < 0 or args.spins < 0 or args.departures + args.spins == 0:
        p.error(f"--departures {args.departures} and --spins {args.spins}: need >= 0, one > 0")
    torch.set_num_threads(args.threads)

    from harv_torchrl.controllers import make_controller
    from harv_torchrl.evaluation.scenarios import states_env
    from harv_torchrl.evaluation.simulate import simulate
    from harv_torchrl.evaluation.tables import summarize_batch
    from harv_torchrl.outputs import OutputError, check_output_file, write_atomic

    if args.out is not None:  # before any flight: a bad path loses no work
        try:
            check_output_file(args.out)
        except OutputError as err:
            raise SystemExit(str(err)) from None
    controllers = {}
    for text in args.specs:  # every spec checked before any flight
        name, kwargs = parse_spec(text)
        try:
            controllers[text] = make_controller(name, **kwargs)
        except (TypeError, ValueError) as err:
            raise SystemExit(f"controller {text!r}: {err}") from None
    x, u = draws(args.departures, args.spins, args.seed)
    groups = {"departures": slice(0, args.departures)} if args.departures else {}
    if args.spins:
        groups["spins"] = slice(args.departures, args.departures + args.spins)
    rows = []
    for text, ctrl in controllers.items():
        env = states_env(x, u, seconds=args.seconds, robust=args.robust, seed=args.seed)
        t0 = time.perf_counter()
        rec = simulate(env, ctrl)
        m = rec.metrics()
        row = {"controller": text, "robust": args.robust, "seconds": time.perf_counter() - t0}
        for group, sl in groups.items():
            s = summarize_batch({k: v[sl] for k, v in m.items()}, rec.end_reason[sl])
            row[group] = {"recovered": s["success_rate"], "p50_ft": s["altitude_lost_ft"]["p50"]}
        rows.append(row)
        cells = ", ".join(
            f"{g} {row[g]['recovered']:.1%} {row[g]['p50_ft'] or float('nan'):,.0f} ft"
            for g in groups
        )
        print(f"{text}{' (robust)' if args.robust else ''}: {cells} ({row['seconds']:.0f} s)")
        sys.stdout.flush()
    if args.out is not None:
        meta = {k: v for k, v in vars(args).items() if k not in ("out", "specs")}
        write_atomic(args.out, json.dumps({"settings": meta, "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
