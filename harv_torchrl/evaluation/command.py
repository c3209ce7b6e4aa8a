"""The ``harv evaluate`` subcommand: argument parser and entry point (registered by
:mod:`harv_torchrl.cli`)."""

from __future__ import annotations

import argparse
import math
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
    ev.add_argument("--scenario", default=None,
                    help="comma list of seed (the seed spin, figures), departures, spins, box: "
                         "held-out sets training never draws from (default: seed, or nothing "
                         "else with --initial-states)")
    ev.add_argument("-n", "--aircraft", type=int, default=1000,
                    help="aircraft per batch scenario (departures, spins, box); default 1000")
    ev.add_argument("--initial-states", default=None, metavar="FILE",
                    help="also fly these states: .csv/.npy/.pt rows of wind-axis "
                         "[V ft/s, alpha, beta rad, p, q, r rad/s, mu, gamma rad, h ft]")
    ev.add_argument("--seed", type=int, default=0, help="seed of the batch scenarios' draws")
    ev.add_argument("--robustness", action="store_true",
                    help="also fly every batch scenario with +/-20%% derivatives, mass, inertia "
                         "and rate-limited actuators (alone: the box, 1,000 aircraft)")
    ev.add_argument("--throttle", action="store_true",
                    help="fly with the throttle (env.throttle): surface-only controllers go to "
                         "military power once recovered; reports the bottom of the pull-out "
                         "(on anyway for a policy trained with the throttle)")
    ev.add_argument("--no-progress", action="store_true", help="no progress bars")
    ev.set_defaults(func=run_evaluate_command)
    return ev


def _scenarios(args: argparse.Namespace) -> list[str]:
    from .report import parse_scenarios

    if args.scenario is None:
        return [] if args.initial_states else ["seed"]
    return parse_scenarios(args.scenario)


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
                                mc_seconds=args.mc_seconds, progress=not args.no_progress,
                                scenarios=_scenarios(args), n=args.aircraft,
                                initial_states=args.initial_states, throttle=args.throttle)
    except CheckpointError as err:
        raise ValueError(str(err)) from None
    for name, row in result.get("seed", {}).items():
        if row["recovered"]:
            line = (f"recovered in {row['time_to_recover_s']:.2f} s, "
                    f"{row['altitude_lost_ft']:,.0f} ft lost")
            if math.isfinite(row["pullout_altitude_lost_ft"]):
                line += f", levelled off {row['pullout_altitude_lost_ft']:,.0f} ft below entry"
        else:
            line = f"not recovered (min altitude {row['min_altitude_ft']:,.0f} ft)"
        print(f"{name:>12}: {line}")
    for tag, summary in result.items():
        if tag == "seed":
            continue
        for name, s in summary["controllers"].items():
            p50 = s["altitude_lost_ft"]["p50"]
            lost = f", altitude lost p50 {p50:,.0f} ft" if p50 is not None else ""
            if s["levelled_off"]:
                lost += (f", {s['levelled_off']} levelled off, bottom of pull-out p50 "
                         f"{s['pullout_altitude_lost_ft']['p50']:,.0f} ft lost")
            print(f"{tag} {name}: {s['success_rate'] * 100:.1f} % of {s['n']} recovered{lost}")
    print(f"wrote {Path(args.out) / 'index.md'}")
    return 0
