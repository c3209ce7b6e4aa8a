"""The ``harv`` command line: trim, spin equilibria, open-loop simulation of the seed spin, the
recovery benchmark (``harv evaluate``), the best-known recovery (``harv optimal``), sweep tables,
training curves and policy export.

Degrees at this edge (surface options), radians and feet everywhere inside.
"""

from __future__ import annotations

import argparse
import math
import sys

import torch

from ..checks import THREADS
from ..evaluation.command import add_evaluate_parser, add_optimal_parser
from .runs import add_run_parsers
from .simulate import add_simulate_parser
from .trim import add_trim_parser


class _Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (``harv: error: ...``), exit code 2."""

    def error(self, message: str):
        where = self.prog.partition(" ")[2]  # the subcommand, e.g. "trim spin"
        self.exit(2, f"harv: error: {where + ': ' if where else ''}{message}\n")


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None


def build_parser() -> argparse.ArgumentParser:
    """The ``harv`` parser: ``--threads`` and one subcommand, each added by the module that
    runs it (:mod:`.trim`, :mod:`.simulate`, ``evaluate`` and ``optimal`` by
    :mod:`harv_torchrl.evaluation.command`, ``summarize``, ``curves`` and ``export`` by
    :mod:`.runs`)."""
    parser = _Parser(prog="harv", description=__doc__)
    parser.add_argument(
        "--threads",
        type=_integer,
        default=1,
        help=f"torch CPU threads, {THREADS.lo}..{THREADS.hi} (default 1)",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    add_trim_parser(sub, _finite)
    add_simulate_parser(sub, _finite)
    add_evaluate_parser(sub, _finite)
    add_optimal_parser(sub, _finite)
    add_run_parsers(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """``harv``: parse ``argv``, run its subcommand; a bad value is one line
    (``harv: error: ...``) on stderr and exit code 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        torch.set_num_threads(THREADS.check("--threads", args.threads, error=ValueError))
        return args.func(args)
    except (ValueError, KeyError) as err:  # an OutputError is a ValueError
        print(f"harv: error: {err}", file=sys.stderr)
        return 2
