"""The ``harv evaluate`` subcommand: argument parser and entry point (registered by
:mod:`harv_torchrl.cli`)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path


def add_evaluate_parser(sub, finite: Callable[[str], float]) -> argparse.ArgumentParser:
    """Add ``evaluate`` to the ``harv`` subparsers ``sub``."""
    ev = sub.add_parser("evaluate", help="benchmark controllers: seed spin figures, metrics, "
                                         "Monte-Carlo and robustness")
    ev.add_argument("--controllers", default="smc,pare",
                    help="comma list of smc, pare, neutral, prospin, rl=<run dir|policy.pt>")
    ev.add_argument("--out", default="outputs/evaluate", help="report directory")
    ev.add_argument("--seconds", type=finite, default=90.0, help="flight after handover, s")
    ev.add_argument("--monte-carlo", type=int, default=0,
                    help="aircraft of held-out upsets (0 = off; the README uses 1000)")
    ev.add_argument("--mc-seconds", type=finite, default=None,
                    help="flight per Monte-Carlo aircraft, s (default: --seconds)")
    ev.add_argument("--seed", type=int, default=0, help="Monte-Carlo seed")
    ev.add_argument("--robustness", action="store_true",
                    help="also the Monte-Carlo with +/-20%% derivatives, mass, inertia and "
                         "rate-limited actuators")
    ev.add_argument("--no-progress", action="store_true", help="no progress bars")
    ev.set_defaults(func=run_evaluate_command)
    return ev


def run_evaluate_command(args: argparse.Namespace) -> int:
    """Run the benchmark, print one line per result; a bad checkpoint becomes a ``ValueError``
    (printed as one line by ``harv``)."""
    from ..controllers import parse_controllers
    from ..training.checkpoint import CheckpointError
    from .report import run_evaluation

    try:
        result = run_evaluation(parse_controllers(args.controllers), args.out,
                                seconds=args.seconds, monte_carlo=args.monte_carlo,
                                seed=args.seed, robustness=args.robustness,
                                mc_seconds=args.mc_seconds, progress=not args.no_progress)
    except CheckpointError as err:
        raise ValueError(str(err)) from None
    for name, row in result["seed"].items():
        if row["recovered"]:
            line = (f"recovered in {row['time_to_recover_s']:.2f} s, "
                    f"{row['altitude_lost_ft']:,.0f} ft lost")
        else:
            line = f"not recovered (min altitude {row['min_altitude_ft']:,.0f} ft)"
        print(f"{name:>12}: {line}")
    for tag in ("monte_carlo", "robustness"):
        for name, s in result.get(tag, {}).get("controllers", {}).items():
            print(f"{tag} {name}: {s['success_rate'] * 100:.1f} % of {s['n']} recovered")
    print(f"wrote {Path(args.out) / 'index.md'}")
    return 0
