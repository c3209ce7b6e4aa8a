"""The ``harv evaluate`` subcommand: argument parser and entry point (registered by
:mod:`harv_torchrl.cli`)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path


def add_evaluate_parser(sub, finite: Callable[[str], float]) -> argparse.ArgumentParser:
    """Add ``evaluate`` to the ``harv`` subparsers ``sub``."""
    ev = sub.add_parser(
        "evaluate",
        help="benchmark controllers: seed spin figures, metrics, Monte-Carlo and robustness",
    )
    ev.add_argument(
        "--controllers",
        default="smc,pare",
        help="comma list of smc, pare, neutral, prospin, rl=<run dir|policy file> (a run "
        "dir: its best_policy.pt, else policy.pt)",
    )
    ev.add_argument("--out", default="outputs/evaluate", help="report directory")
    ev.add_argument("--seconds", type=finite, default=90.0, help="flight after handover, s")
    ev.add_argument(
        "--monte-carlo",
        type=int,
        default=0,
        help="aircraft of held-out upsets (0 = off; docs/evaluation.md uses 1000)",
    )
    ev.add_argument(
        "--mc-seconds",
        type=finite,
        default=None,
        help="flight per Monte-Carlo aircraft, s (default: --seconds)",
    )
    ev.add_argument(
        "--scenario",
        default=None,
        help="comma list of seed (the seed spin, figures), departures, spins, box: "
        "held-out sets training never draws from (default: seed, or nothing "
        "else with --initial-states)",
    )
    ev.add_argument(
        "-n",
        "--aircraft",
        type=int,
        default=1000,
        help="aircraft per batch scenario (departures, spins, box); default 1000",
    )
    ev.add_argument(
        "--initial-states",
        default=None,
        metavar="FILE",
        help="also fly these states: .csv/.npy/.pt rows of wind-axis "
        "[V ft/s, alpha, beta rad, p, q, r rad/s, mu, gamma rad, h ft]",
    )
    ev.add_argument("--seed", type=int, default=0, help="seed of the batch scenarios' draws")
    ev.add_argument(
        "--robustness",
        action="store_true",
        help="also fly every batch scenario with +/-20%% derivatives, mass, inertia "
        "and rate-limited actuators (alone: the box, 1,000 aircraft)",
    )
    ev.add_argument(
        "--throttle",
        action="store_true",
        help="fly with the throttle (env.throttle): surface-only controllers go to "
        "military power once recovered; reports the bottom of the pull-out "
        "(on anyway for a policy trained with the throttle)",
    )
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
    from ..policies.checkpoint import CheckpointError
    from .report import run_evaluation

    try:
        result = run_evaluation(
            parse_controllers(args.controllers),
            args.out,
            seconds=args.seconds,
            monte_carlo=args.monte_carlo,
            seed=args.seed,
            robustness=args.robustness,
            mc_seconds=args.mc_seconds,
            progress=not args.no_progress,
            scenarios=_scenarios(args),
            n=args.aircraft,
            initial_states=args.initial_states,
            throttle=args.throttle,
        )
    except CheckpointError as err:
        raise ValueError(str(err)) from None
    for name, row in result.get("seed", {}).items():
        if row["recovered"]:
            line = (
                f"recovered in {row['time_to_recover_s']:.2f} s, "
                f"{row['altitude_lost_ft']:,.0f} ft lost"
            )
            if math.isfinite(row["pullout_altitude_lost_ft"]):
                line += f", levelled off {row['pullout_altitude_lost_ft']:,.0f} ft below entry"
        else:
            line = f"not recovered (min altitude {row['min_altitude_ft']:,.0f} ft)"
        if "x_best_known" in row and math.isfinite(row["x_best_known"]):
            line += f" ({row['x_best_known']:.2f} x best known)"
        print(f"{name:>12}: {line}")
    for tag, summary in result.items():
        if tag in ("seed", "seed_best_known_ft"):
            continue
        for name, s in summary["controllers"].items():
            p50 = s["altitude_lost_ft"]["p50"]
            lost = f", altitude lost p50 {p50:,.0f} ft" if p50 is not None else ""
            if s["levelled_off"]:
                lost += (
                    f", {s['levelled_off']} levelled off, bottom of pull-out p50 "
                    f"{s['pullout_altitude_lost_ft']['p50']:,.0f} ft lost"
                )
            xb = s.get("x_best_known", {}).get("p50")
            if xb is not None:
                lost += f", p50 {xb:.2f} x best known"
            print(f"{tag} {name}: {s['success_rate'] * 100:.1f} % of {s['n']} recovered{lost}")
    print(f"wrote {Path(args.out) / 'index.md'}")
    return 0


def add_optimal_parser(sub, finite: Callable[[str], float]) -> argparse.ArgumentParser:
    """Add ``optimal`` (the best-known recovery, :mod:`harv_torchrl.evaluation.optimal`)."""
    op = sub.add_parser(
        "optimal",
        help="best-known recovery of each aircraft by trajectory "
        "optimisation through the plant (a bound for evaluate)",
    )
    op.add_argument(
        "--scenario",
        default="seed",
        help="seed (default), departures, spins or box (the evaluate draws)",
    )
    op.add_argument(
        "-n", "--aircraft", type=int, default=16, help="aircraft of a batch scenario (default 16)"
    )
    op.add_argument("--seed", type=int, default=0, help="seed of the batch scenario's draw")
    op.add_argument(
        "--initial-states",
        default=None,
        metavar="FILE",
        help="bound these states instead (the evaluate file format)",
    )
    op.add_argument(
        "--warm-start",
        default="smc,pare",
        help="comma list of controllers whose flights start the optimiser "
        "(e.g. smc,pare,rl=docs/policies/generalist)",
    )
    op.add_argument("--iterations", type=int, default=200, help="Adam iterations (default 200)")
    op.add_argument(
        "--fractions",
        default=",".join(str(f) for f in _fractions()),
        help="recovery times tried, as fractions of each warm start's",
    )
    op.add_argument(
        "--restarts",
        type=int,
        default=1,
        help="rows per fraction (the first unperturbed, the others noisy)",
    )
    op.add_argument(
        "--seconds", type=finite, default=90.0, help="flight of the warm starts, s (default 90)"
    )
    op.add_argument(
        "--verify-every",
        type=int,
        default=100,
        help="iterations between re-flights of every row, the bound's convergence (default 100)",
    )
    op.add_argument(
        "--no-compile",
        action="store_true",
        help="integrate eagerly (torch.compile costs minutes the first time, then "
        "is cached; it is about 7x faster per iteration)",
    )
    op.add_argument("--out", default="outputs/optimal", help="output directory")
    op.set_defaults(func=run_optimal_command)
    return op


def _fractions() -> tuple[float, ...]:
    from .optimal import FRACTIONS

    return FRACTIONS


def run_optimal_command(args: argparse.Namespace) -> int:
    """Run ``harv optimal`` and print one line per aircraft (at most 20) and the file paths."""
    from ..analysis.optimal import OptimalConfig
    from ..controllers import parse_controllers
    from .optimal import run_optimal

    try:
        fractions = tuple(float(f) for f in str(args.fractions).split(",") if f.strip())
    except ValueError:
        raise ValueError(
            f"--fractions {args.fractions!r} is not a comma list of numbers in (0, 1]"
        ) from None
    if args.iterations < 0:
        raise ValueError(f"--iterations must be >= 0, got {args.iterations}")
    if args.verify_every < 1:
        raise ValueError(f"--verify-every must be >= 1 iteration, got {args.verify_every}")
    from ..policies.checkpoint import CheckpointError

    cfg = OptimalConfig(iterations=args.iterations)
    try:
        res = run_optimal(
            args.out,
            scenario=None if args.initial_states else args.scenario,
            n=args.aircraft,
            seed=args.seed,
            initial_states=args.initial_states,
            warm=parse_controllers(args.warm_start),
            cfg=cfg,
            fractions=fractions,
            restarts=args.restarts,
            seconds=args.seconds,
            verify_every=args.verify_every,
            compile=not args.no_compile,
        )
    except CheckpointError as err:
        raise ValueError(str(err)) from None
    lost, t = res["altitude_lost_ft"], res["time_to_recover_s"]
    for i in range(min(lost.shape[0], 20)):
        if math.isfinite(float(lost[i])):
            print(
                f"aircraft {i}: best known {float(lost[i]):,.0f} ft lost, recovered in "
                f"{float(t[i]):.2f} s ({res['source'][i]})"
            )
        else:
            print(f"aircraft {i}: no recovery found")
    print(f"wrote {Path(args.out) / 'bound.pt'} and {Path(args.out) / 'optimal.json'}")
    return 0
