"""The ``harv`` command line: trim, spin equilibria, open-loop simulation of the seed spin, the
recovery benchmark (``harv evaluate``), the best-known recovery (``harv optimal``), sweep tables,
training curves and policy export.

Degrees at this edge (surface options), radians and feet everywhere inside.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import torch

from .dynamics import DEG, IDLE_THRUST_LBF, MILITARY_THRUST_LBF, RAD2DEG
from .evaluation.command import add_evaluate_parser, add_optimal_parser
from .outputs import (
    check_output_dir,
    check_output_file,
    refuse_links,
    text_writer,
    write_atomic,
)

#: Most torch CPU threads ``--threads`` accepts.
MAX_THREADS: int = 1024
#: Ranges of ``harv trim spin``: surfaces deg (paper Table 1 limits), thrust lbf, altitude ft.
TRIM_SPIN_RANGES: dict[str, tuple[float, float]] = {
    "de": (-25.0, 10.0),
    "da": (-25.0, 25.0),
    "dr": (-30.0, 30.0),
    "thrust": (0.0, MILITARY_THRUST_LBF),
    "altitude": (0.0, 60_000.0),
}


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


def _print_trim(result, as_json: bool) -> None:
    if as_json:
        print(json.dumps(result.to_json(), indent=2))
        return
    s, c = result.state, result.controls
    print(
        f"altitude {result.altitude:.0f} ft   residual {result.residual:.2e}   "
        f"({result.iterations} iterations)"
    )
    print(
        f"  V {s['V']:.2f} ft/s   alpha {s['alpha'] * RAD2DEG:.3f} deg   "
        f"beta {s['beta'] * RAD2DEG:.3f} deg   mu {s['mu'] * RAD2DEG:.3f} deg   "
        f"gamma {s['gamma'] * RAD2DEG:.3f} deg"
    )
    print(f"  p {s['p']:.4f}  q {s['q']:.4f}  r {s['r']:.4f} rad/s")
    print(
        f"  de {c['de'] * RAD2DEG:.3f} deg   da {c['da'] * RAD2DEG:.3f} deg   "
        f"dr {c['dr'] * RAD2DEG:.3f} deg   thrust {c['thrust']:.1f} lbf"
    )
    print("  modes:")
    for m in result.modes:
        lam = m.eigenvalue
        extra = f"period {m.period_s:.2f} s" if m.period_s else ""
        print(
            f"    {m.name:<22} {lam.real:+.4f} {lam.imag:+.4f}j  zeta {m.damping_ratio:+.3f}  "
            f"{'stable' if m.stable else 'UNSTABLE':<8} {extra}  "
            f"[{', '.join(m.dominant_states)}]"
        )


def _cmd_trim(args) -> int:
    from .analysis import spin_equilibrium, trim_level

    if args.kind == "level":
        result = trim_level(args.speed, args.altitude)
    else:
        for name, (lo, hi) in TRIM_SPIN_RANGES.items():
            value = getattr(args, name)
            if not lo <= value <= hi:
                raise ValueError(f"--{name} must be in [{lo:g}, {hi:g}], got {value!r}")
        result = spin_equilibrium(
            args.de * DEG, args.da * DEG, args.dr * DEG, args.thrust, altitude=args.altitude
        )
    _print_trim(result, args.json)
    return 0


#: Longest ``harv simulate`` flight (hold + controlled), s; the flight also ends at the ground.
SIMULATE_MAX_SECONDS: float = 3_600.0


def _cmd_simulate(args) -> int:
    from .plotting import twelve_panel
    from .scenario import fixed, seed_scenario

    if not 0 < args.seconds <= SIMULATE_MAX_SECONDS:
        raise ValueError(
            f"--seconds must be in (0, {SIMULATE_MAX_SECONDS:g}], got {args.seconds:g}"
        )
    if not 0 <= args.hold <= SIMULATE_MAX_SECONDS:
        raise ValueError(f"--hold must be in [0, {SIMULATE_MAX_SECONDS:g}], got {args.hold:g}")
    import csv

    from tqdm import tqdm

    from .scenario import DT, Trajectory

    surfaces = (args.de * DEG, args.da * DEG, args.dr * DEG)
    out = check_output_dir(args.out)
    csv_path, png_path = out / "trajectory.csv", out / "trajectory.png"
    refuse_links([csv_path, png_path])
    # Every step is streamed to the CSV as it is integrated; the figure keeps every 10th
    # sample (0.1 s). The flight stops at ground impact, so a long --seconds costs only the
    # flight that exists.
    total = round((args.hold + args.seconds) / DT)
    flown = []

    def fly(fh) -> None:
        writer = csv.writer(fh)
        writer.writerow(Trajectory.CSV_HEADER)
        with tqdm(
            total=total, unit="step", desc="simulate", disable=args.no_progress, leave=False
        ) as bar:

            def stream(t, y, u):
                writer.writerow([t, *y.tolist(), *u.tolist()])
                bar.update(1)

            flown.append(
                seed_scenario(
                    fixed(surfaces),
                    args.seconds,
                    hold=args.hold,
                    stop_at_ground=True,
                    record_every=10,
                    on_sample=stream,
                )
            )

    write_atomic(csv_path, text_writer(fly))
    traj = flown[0]
    twelve_panel(
        {f"de={args.de:g} da={args.da:g} dr={args.dr:g} deg": traj},
        png_path,
        title=f"Seed spin, {args.hold:g} s pro-spin hold, then fixed surfaces",
    )
    last = traj.outputs[-1]
    summary = {
        "csv": str(csv_path),
        "png": str(png_path),
        "final": {
            "t_s": float(traj.t[-1]),
            "alpha_rad": float(last[1]),
            "omega_rad_s": float(last[3:6].norm()),
            "h_ft": float(last[12]),
        },
    }
    print(
        json.dumps(summary, indent=2)
        if args.json
        else f"wrote {png_path} and {csv_path}; at t={summary['final']['t_s']:.1f} s: "
        f"alpha {float(last[1]) * RAD2DEG:.1f} deg, |omega| {float(last[3:6].norm()):.3f} "
        f"rad/s, h {float(last[12]):.0f} ft"
    )
    return 0


def _cmd_summarize(args) -> int:
    from .training.summarize import collect, write

    rows = collect(args.dir)
    csv_path, md_path, md = write(rows, args.dir)
    print(md, end="")
    print(f"wrote {csv_path} and {md_path}")
    return 0


def _cmd_export(args) -> int:
    from .training.export import export

    path = export(args.policy, args.format, args.out)
    print(f"wrote {path}")
    return 0


def _cmd_curves(args) -> int:
    from .training.curves import DEFAULT_TAGS, plot_curves

    runs = {}
    for item in args.runs:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise ValueError(f"run {item!r} is not NAME=RUN_DIR")
        runs[name] = path
    tags = (
        tuple(t.strip() for t in args.tags.split(",") if t.strip()) if args.tags else DEFAULT_TAGS
    )
    if not tags:
        raise ValueError(f"--tags {args.tags!r} names no tag; give a comma list of scalar tags")
    check_output_file(args.out)
    png = plot_curves(runs, args.out, tags=tags, title=args.title)
    print(f"wrote {png}")
    return 0


def _threads(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not 1 <= value <= MAX_THREADS:
        raise argparse.ArgumentTypeError(f"must be in [1, {MAX_THREADS}], got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="harv", description=__doc__)
    parser.add_argument(
        "--threads",
        type=_threads,
        default=1,
        help=f"torch CPU threads, 1..{MAX_THREADS} (default 1)",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    trim = sub.add_parser("trim", help="level-flight trim or a spin equilibrium")
    tsub = trim.add_subparsers(dest="kind", required=True)
    level = tsub.add_parser("level", help="wings-level straight and level flight")
    level.add_argument("--speed", type=_finite, required=True, help="airspeed, ft/s")
    level.add_argument("--altitude", type=_finite, required=True, help="altitude, ft")
    spin = tsub.add_parser("spin", help="equilibrium of the 8 paper states for fixed controls")
    spin.add_argument("--de", type=_finite, required=True, help="stabilator, deg")
    spin.add_argument("--da", type=_finite, default=0.0, help="aileron, deg")
    spin.add_argument("--dr", type=_finite, default=0.0, help="rudder, deg")
    spin.add_argument("--thrust", type=_finite, default=IDLE_THRUST_LBF, help="thrust, lbf")
    spin.add_argument("--altitude", type=_finite, default=15_000.0, help="altitude, ft")
    for p in (level, spin):
        p.add_argument("--json", action="store_true", help="print JSON")
    trim.set_defaults(func=_cmd_trim)

    sim = sub.add_parser(
        "simulate",
        help="the seed spin scenario open loop: PNG + CSV (every "
        "0.01 s step, streamed; stops at the ground)",
    )
    sim.add_argument(
        "--seconds",
        type=_finite,
        required=True,
        help=f"seconds after handover (at most {SIMULATE_MAX_SECONDS:g})",
    )
    sim.add_argument("--hold", type=_finite, default=30.0, help="pro-spin hold, s (default 30)")
    sim.add_argument("--de", type=_finite, default=0.0, help="stabilator after handover, deg")
    sim.add_argument("--da", type=_finite, default=0.0, help="aileron after handover, deg")
    sim.add_argument("--dr", type=_finite, default=0.0, help="rudder after handover, deg")
    sim.add_argument("--out", default="outputs/simulate", help="output directory")
    sim.add_argument("--json", action="store_true", help="print a JSON summary")
    sim.add_argument("--no-progress", action="store_true", help="no progress bar")
    sim.set_defaults(func=_cmd_simulate)

    add_evaluate_parser(sub, _finite)
    add_optimal_parser(sub, _finite)

    summ = sub.add_parser("summarize", help="table of a Hydra multirun's runs and metrics")
    summ.add_argument("dir", help="multirun directory (or any folder of run directories)")
    summ.set_defaults(func=_cmd_summarize)

    cur = sub.add_parser("curves", help="training curves of runs side by side (PNG)")
    cur.add_argument("runs", nargs="+", help="NAME=RUN_DIR (its tb/ events)")
    cur.add_argument("--tags", default=None, help="comma list of scalar tags")
    cur.add_argument("--out", default="outputs/curves.png", help="PNG path")
    cur.add_argument("--title", default="", help="figure title")
    cur.set_defaults(func=_cmd_curves)

    exp = sub.add_parser(
        "export",
        help="a trained MLP policy as one torch.export, ONNX or TorchScript "
        "file (raw observation in, surface commands in rad out)",
    )
    exp.add_argument("policy", help="run directory or policy.pt")
    exp.add_argument(
        "--format",
        default="export",
        help="export (a torch.export program, .pt2; the default), onnx (from that program) or "
        "torchscript (deprecated by torch)",
    )
    exp.add_argument("--out", default=None, help="file (default: policy.pt2 beside the policy)")
    exp.set_defaults(func=_cmd_export)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    try:
        return args.func(args)
    except (ValueError, KeyError) as err:  # an OutputError is a ValueError
        print(f"harv: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
