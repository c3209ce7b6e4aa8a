"""``harv trim``: level-flight trim, or a spin equilibrium of the 8 paper states for fixed
controls, with the linearisation's modes (surfaces in degrees at this edge)."""

from __future__ import annotations

import json

from ..dynamics import DEG, IDLE_THRUST_LBF, MILITARY_THRUST_LBF, RAD2DEG

#: Ranges of ``harv trim spin``: surfaces deg (paper Table 1 limits), thrust lbf, altitude ft.
TRIM_SPIN_RANGES: dict[str, tuple[float, float]] = {
    "de": (-25.0, 10.0),
    "da": (-25.0, 25.0),
    "dr": (-30.0, 30.0),
    "thrust": (0.0, MILITARY_THRUST_LBF),
    "altitude": (0.0, 60_000.0),
}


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
    from ..analysis import spin_equilibrium, trim_level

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


def add_trim_parser(sub, finite) -> None:
    """``harv trim level|spin`` on the subparsers ``sub`` (``finite``: a finite-float type)."""
    trim = sub.add_parser("trim", help="level-flight trim or a spin equilibrium")
    tsub = trim.add_subparsers(dest="kind", required=True)
    level = tsub.add_parser("level", help="wings-level straight and level flight")
    level.add_argument("--speed", type=finite, required=True, help="airspeed, ft/s")
    level.add_argument("--altitude", type=finite, required=True, help="altitude, ft")
    spin = tsub.add_parser("spin", help="equilibrium of the 8 paper states for fixed controls")
    spin.add_argument("--de", type=finite, required=True, help="stabilator, deg")
    spin.add_argument("--da", type=finite, default=0.0, help="aileron, deg")
    spin.add_argument("--dr", type=finite, default=0.0, help="rudder, deg")
    spin.add_argument("--thrust", type=finite, default=IDLE_THRUST_LBF, help="thrust, lbf")
    spin.add_argument("--altitude", type=finite, default=15_000.0, help="altitude, ft")
    for p in (level, spin):
        p.add_argument("--json", action="store_true", help="print JSON")
    trim.set_defaults(func=_cmd_trim)
