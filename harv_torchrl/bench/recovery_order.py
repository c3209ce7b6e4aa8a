"""Which part of the recovered condition a controller meets last, and how long the bank takes.

``python -m harv_torchrl.bench.recovery_order [--controllers smc,rl=DIR] [--scenario departures]
[-n 100] [--seed 2]``.

Each controller flies a held-out batch (``harv evaluate``'s aircraft, nominal plant), and so does
the batch's best-known recovery where ``harv optimal`` stored one: its open-loop histories,
replayed. Only the aircraft whose best is the optimiser's own are flown then, by every
controller: for the others the best is a warm start's closed-loop flight, whose stored history
(its surfaces averaged over each knot) does not replay to the recovery that was measured. An
aircraft recovers at the first sample from which the recovered condition holds for ``hold_s``
(:class:`~harv_torchrl.envs.terms.RecoveryCriteria`). For each of its four parts (body rate,
alpha, beta, bank) the *entry* is the sample from which that part alone holds without a break
up to the recovery; the part with the latest entry is the one met last, the one that set the
time of recovery and so the altitude lost (every part tied at the latest entry is counted).

The *bank capture* is the time from the body rate's entry to the recovery during which the bank
is still outside its tolerance: the rotation is already stopped and the wings are not yet
level. The table gives its total per recovered aircraft and the median body rate and angle of
attack flown in it (docs/experiments.md, "Where the altitude goes").
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import torch

from ..envs.terms import RecoveryCriteria, recovery_errors
from .common import batch_parser, check_batch

#: The recovered condition's parts, in :func:`~harv_torchrl.envs.terms.recovery_margins` order.
PARTS: tuple[str, ...] = ("rate", "alpha", "beta", "bank")


def entries(errors: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """``(N, 4)`` sample indices: from which sample each part of the condition holds without a
    break up to sample ``k`` (``errors`` ``(N, T, 4)``, each part's error over its tolerance,
    held below 1; ``k`` ``(N,)`` the recovery index, -1 where none, whose rows are -1)."""
    n, T, _ = errors.shape
    t = torch.arange(T, device=errors.device).view(1, T, 1)
    upto = t <= k.view(n, 1, 1)
    broken = (errors >= 1.0) & upto
    # the last broken sample before k, + 1; 0 where a part held from the start
    last = torch.where(broken, t, -1).amax(1)
    return torch.where((k >= 0).view(n, 1), last + 1, torch.full_like(last, -1))


def met_last(e: torch.Tensor) -> torch.Tensor:
    """``(N, 4)`` bool: the parts with the latest :func:`entries` ``e`` of each aircraft (ties
    all count; rows of aircraft that never recovered are all False)."""
    return (e == e.amax(-1, keepdim=True)) & (e >= 0)


def bank_capture(errors: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """``(N, T)`` bool: the samples of each aircraft's bank capture (module docstring): from the
    body rate's entry (:func:`entries`) up to the recovery ``k``, with the bank outside its
    tolerance (``errors`` ``(N, T, 4)``; empty where ``k`` is -1)."""
    n, T, _ = errors.shape
    t = torch.arange(T, device=errors.device).view(1, T)
    rate_in = entries(errors, k)[:, :1]
    return (t >= rate_in) & (t < k.view(n, 1)) & (errors[..., 3] >= 1.0)


def summarize(rec, period: float, criteria: RecoveryCriteria = RecoveryCriteria()) -> dict:
    """The table's row of one flown batch (a :class:`~harv_torchrl.evaluation.simulate.Record`
    sampled every ``period`` s); recovered, altitude and time are :meth:`Record.metrics`'."""
    from ..dynamics.state import OUTPUTS

    m = rec.metrics()
    ok = m["recovered"]
    # the recovery's sample, from the metrics' own time to recover (-1 where none)
    k = torch.where(ok, torch.round(m["time_to_recover_s"].nan_to_num(0) / period), -1).long()
    errors = recovery_errors(rec.outputs, rec.target, criteria)
    e = entries(errors, k)
    last = met_last(e)
    window = bank_capture(errors, k)
    rate = rec.outputs[..., [OUTPUTS.index(c) for c in "pqr"]].norm(dim=-1)
    alpha = torch.rad2deg(rec.outputs[..., OUTPUTS.index("alpha")])
    n_ok = int(ok.sum())
    # the samples up to each recovery (none where there is none)
    before = torch.arange(alpha.shape[-1]).view(1, -1) <= k.view(-1, 1)

    def med(x: torch.Tensor) -> float | None:  # interpolated, as harv evaluate's tables
        return float(x.double().quantile(0.5)) if x.numel() else None

    return {
        "aircraft": int(k.numel()),
        "recovered": n_ok,
        "altitude_lost_p50_ft": med(m["altitude_lost_ft"][ok]),
        "time_to_recover_p50_s": med(m["time_to_recover_s"][ok]),
        "met_last": {p: int(last[:, i].sum()) for i, p in enumerate(PARTS)},
        "ties": int((last.sum(-1) > 1).sum()),
        "entry_p50_s": {p: med(e[ok, i] * period) for i, p in enumerate(PARTS)},
        "bank_capture_s_per_aircraft": float(window.sum()) * period / n_ok if n_ok else None,
        "bank_capture_rate_p50_rad_s": med(rate[window]),
        "bank_capture_alpha_p50_deg": med(alpha[window]),
        "alpha_min_p50_deg": med(alpha.masked_fill(~before, math.inf).amin(-1)[ok]),
    }


def measure(
    controllers: list[str], scenario: str, n: int, seed: int, seconds: float
) -> tuple[dict, dict]:
    """Every controller's row, then the best known's where a bound of the batch is stored (all
    on the bound's own aircraft then, module docstring); and each one's ``(record, period,
    aircraft indices)`` for :func:`plot_aircraft`."""
    from ..controllers import controller_names, make_controller
    from ..evaluation.bounds import load_bound, optimised_rows
    from ..evaluation.open_loop import OpenLoop
    from ..evaluation.scenarios import control_period_of, scenario_aircraft
    from ..evaluation.simulate import simulate

    aircraft = scenario_aircraft(scenario, n, seed=seed)
    n = aircraft.states.shape[0]
    bound = load_bound(aircraft.states)
    own = None if bound is None else optimised_rows(bound)
    if own is None or own.numel() == 0:
        bound = None  # no stored history replays: fly every aircraft, no best-known row
    idx = torch.arange(n) if bound is None else own
    rows, flights = {}, {}
    for spec, name in controller_names(controllers).items():
        ctrl = make_controller(spec)
        period = control_period_of(ctrl)
        rec = simulate(aircraft.env(idx, seconds=seconds, period=period), ctrl)
        rows[name], flights[name] = summarize(rec, period), (rec, period, idx.tolist())
    if bound is not None:
        period = float(bound["settings"]["config"]["period"])
        env = aircraft.env(idx, seconds=seconds, period=period)
        rec = simulate(env, OpenLoop(bound["commands"][idx], period))
        rows["best known"] = summarize(rec, period)
        flights["best known"] = (rec, period, idx.tolist())
    table = {
        "scenario": scenario,
        "n": n,
        "seed": seed,
        "seconds": seconds,
        "aircraft_flown": idx.tolist(),
        "rows": rows,
    }
    return table, flights


def plot_aircraft(flights: dict, i: int, path: Path, *, seconds: float = 12.0) -> Path:
    """One aircraft's bank, body rate, angle of attack and surfaces under every controller that
    flew it (the first ``seconds`` after handover), with the recovered condition's bank, rate and
    alpha tolerances, to ``path`` (PNG)."""
    from ..dynamics.state import OUTPUTS
    from ..plotting import plt, save_figure

    if not any(i in rows for _rec, _period, rows in flights.values()):
        raise ValueError(f"no controller flew aircraft {i}")
    crit = RecoveryCriteria()
    fig, axes = plt.subplots(6, 1, figsize=(8, 12.5), sharex=True)
    alpha_d = None
    for name, (rec, _period, rows) in flights.items():
        if i not in rows:
            continue
        j = rows.index(i)
        alpha_d = float(torch.rad2deg(rec.target[j, 0]))
        keep = (rec.t <= seconds) & rec.alive[j]
        t, y, u = rec.t[keep], rec.outputs[j, keep], rec.surfaces[j, keep]
        rate = y[:, [OUTPUTS.index(c) for c in "pqr"]].norm(dim=-1)
        deg = torch.rad2deg
        series = (deg(y[:, OUTPUTS.index("mu")]), rate, deg(y[:, OUTPUTS.index("alpha")]))
        for ax, v in zip(axes, (*series, deg(u[:, 0]), deg(u[:, 1]), deg(u[:, 2])), strict=True):
            ax.plot(t, v, label=name)
    mu_tol, alpha_tol = (float(torch.rad2deg(torch.tensor(v))) for v in (crit.mu, crit.alpha))
    for v in (-mu_tol, mu_tol):
        axes[0].axhline(v, color="grey", lw=0.6, ls="--")
    axes[1].axhline(crit.rate, color="grey", lw=0.6, ls="--")
    for v in (alpha_d - alpha_tol, alpha_d + alpha_tol):
        axes[2].axhline(v, color="grey", lw=0.6, ls="--")
    labels = (
        "bank mu (deg)",
        "|omega| (rad/s)",
        "alpha (deg)",
        "stabilator (deg)",
        "aileron (deg)",
        "rudder (deg)",
    )
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time after handover (s)")
    return save_figure(fig, path, title=f"aircraft {i}: dashed, the recovered condition's bounds")


def main(argv: list[str] | None = None) -> None:
    from ..controllers import parse_controllers

    p = batch_parser(__doc__.splitlines()[0], "smc,rl=docs/policies/smooth/seed0")
    p.add_argument("--json", type=Path, default=None, help="also write the rows as JSON")
    p.add_argument("--figure", type=Path, default=None, help="PNG of one aircraft's flights")
    p.add_argument("--aircraft", type=int, default=0, help="the aircraft --figure draws")
    a = p.parse_args(argv)
    check_batch(p, a)
    if not 0 <= a.aircraft < a.n:
        p.error(f"--aircraft must be in [0, {a.n - 1}] (-n {a.n}), got {a.aircraft}")
    try:
        specs = parse_controllers(a.controllers)
    except ValueError as err:
        p.error(str(err))
    torch.set_num_threads(a.threads)
    try:
        out, flights = measure(specs, a.scenario, a.n, a.seed, a.seconds)
    except ValueError as err:  # an unknown controller name, a policy file that is not one
        p.error(str(err))
    flown = len(out["aircraft_flown"])
    print(
        f"{a.scenario}, --seed {a.seed}, {a.seconds:g} s: {flown} of {out['n']} aircraft"
        + (" (the best known's own)" if "best known" in out["rows"] else "")
    )

    def cell(v, width: int, fmt: str) -> str:
        return f"{'-' if v is None else format(v, fmt):>{width}}"

    print(
        f"{'controller':<34} {'recovered':>9} {'ft p50':>7} {'s p50':>6}  "
        + " ".join(f"{'last ' + q:>10}" for q in PARTS)
        + f" {'ties':>5}  entry p50 s (rate/alpha/beta/bank)"
        + "  bank capture: s, rad/s p50, alpha deg p50  min alpha p50"
    )
    for name, r in out["rows"].items():
        entry = "/".join(cell(v, 0, ".1f") for v in r["entry_p50_s"].values())
        print(
            f"{name:<34} {r['recovered']:>4}/{r['aircraft']:<4} "
            f"{cell(r['altitude_lost_p50_ft'], 7, '.0f')} "
            f"{cell(r['time_to_recover_p50_s'], 6, '.2f')}  "
            + " ".join(f"{r['met_last'][q]:>10}" for q in PARTS)
            + f" {r['ties']:>5}  {entry:>34}  "
            + f"{cell(r['bank_capture_s_per_aircraft'], 0, '.2f')}, "
            + f"{cell(r['bank_capture_rate_p50_rad_s'], 0, '.2f')}, "
            + cell(r["bank_capture_alpha_p50_deg"], 0, ".1f")
            + f"  {cell(r['alpha_min_p50_deg'], 0, '.1f')}"
        )
    if a.json:
        a.json.write_text(json.dumps(out, indent=2))
    if a.figure:
        try:
            print(f"figure: {plot_aircraft(flights, a.aircraft, a.figure)}")
        except ValueError as err:  # an aircraft outside the best known's own
            p.error(f"--aircraft {a.aircraft}: {err}; flown: {out['aircraft_flown']}")


if __name__ == "__main__":
    main()
