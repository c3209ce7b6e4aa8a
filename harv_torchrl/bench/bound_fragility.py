"""How much of the best-known recovery survives a small change of the aircraft or its commands.

``python -m harv_torchrl.bench.bound_fragility [--controllers smc,rl=DIR] [--scenario departures]
[-n 100] [--seed 2] [--spreads 0.02,0.05,0.2] [--noise 0.05,0.1,0.2] [--seconds 40]``.

The bound of a held-out batch (``harv optimal``'s stored histories) is an open-loop history per
aircraft, optimised on the nominal airframe with ideal surfaces. A learned policy is trained on
airframes spread by +/-20 % with rate-limited surfaces and is judged against that bound. This
bench flies the bound's own aircraft (as :mod:`.recovery_order`: those whose best is the
optimiser's, so that their history replays) under the conditions a policy meets and the bound
never did, and asks how much of its lead is left:

- ``nominal``: the benchmark's plant (the history replays its own altitude);
- ``spread s``: airframes drawn with +/- s on every derivative column, mass and inertia
  (``env.param_spread``'s draw, seeded by ``--draw-seed``, the same airframes for every
  controller), ideal surfaces;
- ``rate-limited``: the training env's surfaces (40/100/82 deg/s), nominal airframe;
- ``delay``: every command one control period late (``env.action_delay=1``: the controller's
  own period, 0.1 s for the histories and the policies, 0.05 s for the SMC and the held
  history);
- ``noise s``: Gaussian noise of s half-travel on every command, a fresh draw each 0.1 s of
  flight shared by every controller (seeded), clipped to travel.

The best known flies its history open loop (``best known``), and open loop up to the time its
nominal recovered condition began (the bound's ``time_to_recover_s``, 2 s before its latch),
then the SMC at the SMC's own control period (``best known, then SMC``: an open-loop history cannot
hold a trim it was not computed for, so on another airframe it may stop the rotation and never
meet the held condition). Each cell is the share recovered, the median over the recovered
aircraft of the altitude lost over the *nominal* best known (and over all of them, an
unrecovered one counted as the worst), and the median surface total variation over the whole
flight: where the open-loop lead lies, and what each controller gives back under the same
change (docs/experiments.md, "The bound
under the training conditions"). It also prints how fast the histories move each surface
before their recovery, against the rate limits (:func:`rate_excess`).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import torch

from .common import batch_parser, check_batch

#: Control periods of delay in the ``delay`` condition.
DELAY: int = 1
#: The noise's grid (s): one draw per aircraft and surface for every interval of it.
NOISE_GRID: float = 0.1


class NoisyCommands(torch.nn.Module):
    """``inner``'s commands plus Gaussian noise of ``sigma`` half-travel per surface, clipped
    to the surfaces' travel. The noise is a function of flight time: one draw per aircraft and
    surface for each :data:`NOISE_GRID` interval, from a table drawn once by a generator seeded
    by ``seed`` (``seconds`` of it; later times reuse its last draw). So two controllers with
    the same ``seed`` meet the same noise at the same time, whatever their control periods."""

    def __init__(self, inner, sigma: float, seed: int, seconds: float = 90.0) -> None:
        super().__init__()
        from ..dynamics import surface_bounds

        self.inner, self.sigma, self.seed = inner, float(sigma), int(seed)
        self.control_period = getattr(inner, "control_period", None)
        self.knots = round(seconds / NOISE_GRID) + 1
        self.lo, self.hi = surface_bounds(dtype=torch.float64)
        self.table: torch.Tensor | None = None

    def forward(self, td):
        td = self.inner(td)
        a = td["action"]
        if self.table is None or self.table.shape[0] != a.shape[0]:
            gen = torch.Generator().manual_seed(self.seed)
            self.table = torch.randn(a.shape[0], self.knots, 3, generator=gen, dtype=torch.float64)
        t = td["time"].reshape(-1).double()
        # float32 flight times sit up to a few 1e-6 s below their grid instant: the margin
        # (a hundredth of the grid) keeps each on its own interval
        k = torch.floor(t / NOISE_GRID + 1e-2).long().clamp(0, self.knots - 1)
        eps = self.table[torch.arange(a.shape[0]), k].to(a)
        lo, hi = self.lo.to(a), self.hi.to(a)
        td["action"] = (a + self.sigma * (hi - lo) / 2 * eps).clamp(lo, hi)
        return td


class OpenLoopThen(torch.nn.Module):
    """The open-loop ``commands`` ``(N, T, 3)`` (knots of ``period``) up to each aircraft's
    ``switch_s`` ``(N,)``, then ``after`` (a controller, called at every step so that its own
    state, if any, follows the flight). It acts at ``after``'s own control period (which must
    divide ``period``), each knot held over its sub-steps."""

    def __init__(self, commands: torch.Tensor, period: float, switch_s, after) -> None:
        super().__init__()
        from ..evaluation.open_loop import OpenLoop
        from ..evaluation.scenarios import control_period_of

        own = control_period_of(after)
        r = round(period / own)
        if r < 1 or abs(r * own - period) > 1e-9:
            raise ValueError(
                f"OpenLoopThen: the controller's period {own} s does not divide the knots' "
                f"{period} s"
            )
        # knot k of the history over sub-steps r*k .. r*k + r - 1 (exact indices: no rounding
        # of t / period at the half knots)
        self.open = OpenLoop(commands.repeat_interleave(r, 1), own)
        self.after, self.control_period = after, own
        self.switch = torch.as_tensor(switch_s, dtype=torch.float64)

    def forward(self, td):
        t = td["time"].squeeze(-1).double()
        a = self.open(td.clone(False))["action"]
        b = self.after(td.clone(False))["action"]
        td["action"] = torch.where((t < self.switch.to(t.device))[:, None], a, b)
        return td


def rate_excess(
    commands: torch.Tensor,
    surfaces: torch.Tensor,
    period: float,
    recovery_s: torch.Tensor,
    limits: torch.Tensor,
) -> dict:
    """How fast the histories ``(N, T, 3)`` move each surface before their recovery: from the
    initial ``surfaces`` ``(N, 3)`` through knot after knot of ``period`` s, the share of the
    steps that start before ``recovery_s`` ``(N,)`` and ask more than ``limits`` ``(3,)``
    rad/s, the share of aircraft with one such step, and the median aircraft's fastest step
    (rad/s); per surface."""
    full = torch.cat((surfaces[:, None].double(), commands.double()), 1)
    rate = full.diff(dim=1).abs() / period  # step k: from knot k-1 (or the start) to knot k
    # the step's start on the env's float32 clock, as the recovery time was measured
    start = torch.arange(rate.shape[1], dtype=torch.float32) * torch.tensor(period).float()
    before = (start[None, :] < recovery_s.float()[:, None])[..., None].expand_as(rate)
    over = (rate > limits.double()) & before
    fastest = torch.where(before, rate, torch.zeros_like(rate)).amax(1)
    return {
        "steps_over_limit": (over.sum((0, 1)) / before.sum((0, 1))).tolist(),
        "aircraft_over_limit": over.any(1).double().mean(0).tolist(),
        "fastest_p50_rad_s": fastest.median(0).values.tolist(),
    }


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None  # strict JSON has no Infinity


def conditions(spreads: list[float], noise: list[float], fixed: bool = True) -> dict[str, dict]:
    """Each condition's name and what it changes: ``env`` keywords, ``noise`` (half-travel);
    ``fixed``: the rate-limited and the delay conditions too."""
    out: dict[str, dict] = {"nominal": {"env": {}, "noise": 0.0}}
    for s in spreads:
        spread = {"coef": s, "mass": s, "inertia": s}
        out[f"spread {s:g}"] = {"env": {"param_spread": spread}, "noise": 0.0}
    if fixed:
        out["rate-limited"] = {"env": {"actuator": "rate_limited"}, "noise": 0.0}
        out["delay"] = {"env": {"action_delay": DELAY}, "noise": 0.0}
    for s in noise:
        out[f"noise {s:g}"] = {"env": {}, "noise": s}
    return out


def cell(
    lost: torch.Tensor,
    recovered: torch.Tensor,
    best: torch.Tensor,
    total_variation: torch.Tensor | None = None,
) -> dict:
    """Share recovered and the median ratio of ``lost`` to ``best`` over the recovered (and
    over all, an unrecovered aircraft counted as the worst: None once half are), and the median
    surface total variation (rad, of every aircraft's flight as flown: one lost early flies
    less of it) where given. Medians of an even count are the lower middle value."""
    ratio = lost.double() / best.double()
    r = ratio[recovered]
    worst = torch.where(recovered, ratio, torch.full_like(ratio, math.inf))
    return {
        "recovered": int(recovered.sum()),
        "aircraft": int(recovered.numel()),
        "x_best_known_p50": float(r.median()) if r.numel() else None,
        # an unrecovered aircraft counted as the worst (inf once half fail): no survivor bias
        "x_best_known_p50_all": _finite(float(worst.sort().values[(worst.numel() - 1) // 2])),
        "altitude_lost_p50_ft": float(lost.double()[recovered].median()) if r.numel() else None,
        "total_variation_p50_rad": (
            None if total_variation is None else float(total_variation.double().median())
        ),
    }


def measure(
    controllers: list[str],
    scenario: str,
    n: int,
    seed: int,
    seconds: float,
    spreads: list[float],
    noise: list[float],
    draw_seed: int = 0,
    fixed: bool = True,
    log=print,
) -> dict:
    """Every condition's row of cells (module docstring; ``fixed``: with the rate-limited and
    delay conditions) and the aircraft flown."""
    from ..controllers import controller_names, make_controller
    from ..dynamics import rate_bounds
    from ..evaluation.bounds import load_bound, optimised_rows
    from ..evaluation.open_loop import OpenLoop
    from ..evaluation.scenarios import control_period_of, scenario_aircraft, states_env
    from ..evaluation.simulate import simulate

    aircraft = scenario_aircraft(scenario, n, seed=seed)
    bound = load_bound(aircraft.states)
    if bound is None:
        raise ValueError(
            f"no stored bound for {scenario} -n {n} --seed {seed} (harv optimal computes one)"
        )
    idx = optimised_rows(bound)
    if idx.numel() == 0:
        raise ValueError(f"the bound of {scenario} -n {n} holds no optimised history to replay")
    best = bound["altitude_lost_ft"][idx]
    period = float(bound["settings"]["config"]["period"])
    commands = bound["commands"][idx].float()
    switch = bound["time_to_recover_s"][idx]
    surfaces = None if aircraft.surfaces is None else aircraft.surfaces[idx]
    start = torch.zeros(idx.numel(), 3) if surfaces is None else surfaces
    rates = rate_excess(commands, start, period, switch, rate_bounds(dtype=torch.float64))

    def fly(ctrl, env_kw: dict, sigma: float):
        env = states_env(
            aircraft.states[idx],
            surfaces,
            seconds=seconds,
            seed=draw_seed,
            control_period=control_period_of(ctrl),
            **env_kw,
        )
        if sigma > 0:  # one noise table for every controller (a function of flight time)
            ctrl = NoisyCommands(ctrl, sigma, seed=draw_seed, seconds=seconds)
        m = simulate(env, ctrl).metrics()
        return m["altitude_lost_ft"], m["recovered"], m["control_total_variation"]

    makers = {
        "best known": lambda: OpenLoop(commands, period),
        "best known, then SMC": lambda: OpenLoopThen(
            commands, period, switch, make_controller("smc")
        ),
    }
    for spec, name in controller_names(controllers).items():
        makers[name] = lambda spec=spec: make_controller(spec)
    rows: dict[str, dict] = {}
    for cname, cond in conditions(spreads, noise, fixed).items():
        rows[cname] = {}
        for name, make in makers.items():
            lost, rec, tv = fly(make(), cond["env"], cond["noise"])
            rows[cname][name] = cell(lost, rec, best, tv)
        log(f"{cname}: " + ", ".join(f"{k} {_fmt(v)}" for k, v in rows[cname].items()))
    return {
        "scenario": scenario,
        "n": n,
        "seed": seed,
        "seconds": seconds,
        "draw_seed": draw_seed,
        "aircraft_flown": idx.tolist(),
        "best_known_p50_ft": float(best.double().median()),
        "history_rates": rates,
        "rows": rows,
    }


def _fmt(c: dict) -> str:
    x, y, tv = c["x_best_known_p50"], c["x_best_known_p50_all"], c["total_variation_p50_rad"]
    return (
        f"{c['recovered']}/{c['aircraft']} {'-' if x is None else format(x, '.2f')} "
        f"({'inf' if y is None else format(y, '.2f')}){'' if tv is None else f', {tv:.1f} rad'}"
    )


def _floats(flag: str, text: str, below: float) -> list[float]:
    """The comma-separated values of ``flag``: each a number in [0, ``below``), no repeats."""
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"{flag} {text!r}: comma-separated numbers, e.g. 0.02,0.05") from None
    if any(not (0 <= v < below and math.isfinite(v)) for v in vals):
        raise ValueError(f"{flag} {text!r}: each value must be in [0, {below:g})")
    if len(set(vals)) < len(vals):
        raise ValueError(f"{flag} {text!r}: a value is repeated")
    return vals


def main(argv: list[str] | None = None) -> None:
    from ..controllers import parse_controllers

    p = batch_parser(__doc__.splitlines()[0], "smc,rl=docs/policies/latch_tracking/seed0")
    p.add_argument("--spreads", default="0.02,0.05,0.2", help="airframe spreads, comma-separated")
    p.add_argument("--noise", default="0.05,0.1,0.2", help="command noise, half-travel")
    p.add_argument("--draw-seed", type=int, default=0, help="the airframes' and noise's seed")
    p.add_argument(
        "--fixed",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="the rate-limited and delay conditions (--no-fixed: without them)",
    )
    p.add_argument("--json", type=Path, default=None, help="also write the rows as strict JSON")
    a = p.parse_args(argv)
    check_batch(p, a)
    try:
        specs = parse_controllers(a.controllers)
        spreads = _floats("--spreads", a.spreads, 1.0)  # a factor 1 - s must stay positive
        noise = _floats("--noise", a.noise, math.inf)
    except ValueError as err:
        p.error(str(err))
    torch.set_num_threads(a.threads)
    try:
        out = measure(
            specs,
            a.scenario,
            a.n,
            a.seed,
            a.seconds,
            spreads,
            noise,
            draw_seed=a.draw_seed,
            fixed=a.fixed,
        )
    except ValueError as err:  # no bound, an unknown controller, a file that is not a policy
        p.error(str(err))
    names = list(next(iter(out["rows"].values())))
    print(
        f"{a.scenario}, --seed {a.seed}, {a.seconds:g} s: {len(out['aircraft_flown'])} of "
        f"{out['n']} aircraft (the best known's own; its nominal p50 "
        f"{out['best_known_p50_ft']:,.0f} ft). Recovered, x nominal best known p50 over "
        "them (and over all, an unrecovered aircraft the worst), surface total variation p50:"
    )
    width = max(24, *(len(n) for n in names))
    print(f"{'condition':<14} " + " ".join(f"{n:>{width}}" for n in names))
    for cname, row in out["rows"].items():
        print(f"{cname:<14} " + " ".join(f"{_fmt(row[n]):>{width}}" for n in names))
    r = out["history_rates"]
    print(
        "the histories before their recovery (stabilator, aileron, rudder): steps faster than "
        "the rate limit "
        + " / ".join(f"{v:.0%}" for v in r["steps_over_limit"])
        + ", aircraft with one "
        + " / ".join(f"{v:.0%}" for v in r["aircraft_over_limit"])
        + ", the median aircraft's fastest "
        + " / ".join(f"{math.degrees(v):.0f}" for v in r["fastest_p50_rad_s"])
        + " deg/s"
    )
    if a.json:
        a.json.write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
