"""``harv simulate``: the seed spin scenario flown open loop with fixed surfaces after the
handover; every 0.01 s step streamed to a CSV, the twelve-panel figure as a PNG."""

from __future__ import annotations

import json

from ..dynamics import DEG, RAD2DEG
from ..outputs import check_output_dir, refuse_links, text_writer, write_atomic

#: Longest ``harv simulate`` flight (hold + controlled), s; the flight also ends at the ground.
SIMULATE_MAX_SECONDS: float = 3_600.0


def _cmd_simulate(args) -> int:
    from ..plotting import twelve_panel
    from ..scenario import fixed, seed_scenario

    if not 0 < args.seconds <= SIMULATE_MAX_SECONDS:
        raise ValueError(
            f"--seconds must be in (0, {SIMULATE_MAX_SECONDS:g}], got {args.seconds:g}"
        )
    if not 0 <= args.hold <= SIMULATE_MAX_SECONDS:
        raise ValueError(f"--hold must be in [0, {SIMULATE_MAX_SECONDS:g}], got {args.hold:g}")
    import csv

    from tqdm import tqdm

    from ..scenario import DT, Trajectory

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


def add_simulate_parser(sub, finite) -> None:
    """``harv simulate`` on the subparsers ``sub`` (``finite``: a finite-float type)."""
    sim = sub.add_parser(
        "simulate",
        help="the seed spin scenario open loop: PNG + CSV (every "
        "0.01 s step, streamed; stops at the ground)",
    )
    sim.add_argument(
        "--seconds",
        type=finite,
        required=True,
        help=f"seconds after handover (at most {SIMULATE_MAX_SECONDS:g})",
    )
    sim.add_argument("--hold", type=finite, default=30.0, help="pro-spin hold, s (default 30)")
    sim.add_argument("--de", type=finite, default=0.0, help="stabilator after handover, deg")
    sim.add_argument("--da", type=finite, default=0.0, help="aileron after handover, deg")
    sim.add_argument("--dr", type=finite, default=0.0, help="rudder after handover, deg")
    sim.add_argument("--out", default="outputs/simulate", help="output directory")
    sim.add_argument("--json", action="store_true", help="print a JSON summary")
    sim.add_argument("--no-progress", action="store_true", help="no progress bar")
    sim.set_defaults(func=_cmd_simulate)
