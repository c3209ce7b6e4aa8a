"""Which part of the recovered condition a controller meets last, and how fast it rolls there.

``python -m harv_torchrl.bench.recovery_order [--controllers smc,rl=DIR] [--scenario departures]
[-n 100] [--seed 2]``.

Each controller flies a held-out batch (``harv evaluate``'s aircraft, nominal plant), and so does
the batch's best-known recovery where ``harv optimal`` stored one: its open-loop histories, on
the aircraft whose best is the optimiser's own (the others' best is a warm start, whose history
is not kept). An aircraft recovers at the first sample from which the recovered condition holds
for ``hold_s`` (:class:`~harv_torchrl.envs.terms.RecoveryCriteria`). For each of its four parts
(body rate, alpha, beta, bank) the *entry* is the sample from which that part alone holds
without a break up to the recovery; the part with the latest entry is the one met last, the one
that set the time of recovery and so the altitude lost.

The *bank capture* is the time an aircraft spends after its body rate first falls below the
condition's rate (the reward's phase-2 threshold, 0.17 rad/s, by default) with the bank still
outside its tolerance, before it recovers; the table gives its total per recovered aircraft and
the median body rate and angle of attack flown in it (docs/experiments.md, "Where the altitude
goes").
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from ..envs.terms import RecoveryCriteria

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


def bank_capture(errors: torch.Tensor, k: torch.Tensor, rate: torch.Tensor) -> torch.Tensor:
    """``(N, T)`` bool: the samples of each aircraft's bank capture (module docstring), from
    ``errors`` ``(N, T, 4)``, ``k`` ``(N,)`` and the body rate ``rate`` ``(N, T)``."""
    n, T, _ = errors.shape
    t = torch.arange(T, device=errors.device).view(1, T)
    slow = errors[..., 0] < 1.0
    first = torch.where(slow.any(1), slow.to(torch.int64).argmax(1), torch.full_like(k, T))
    return (t >= first.view(n, 1)) & (t < k.view(n, 1)) & (errors[..., 3] >= 1.0)


def summarize(rec, period: float, criteria: RecoveryCriteria = RecoveryCriteria()) -> dict:
    """The table's row of one flown batch (a :class:`~harv_torchrl.evaluation.simulate.Record`)."""
    from ..dynamics.state import OUTPUTS
    from ..evaluation.metrics import recovery_errors, recovery_index

    errors = recovery_errors(rec.outputs, rec.target, criteria)
    cond = (errors < 1.0).all(-1) & rec.alive
    k = recovery_index(cond, round(criteria.hold_s / period))
    ok = k >= 0
    rate = rec.outputs[..., [OUTPUTS.index(c) for c in "pqr"]].norm(dim=-1)
    alpha = rec.outputs[..., OUTPUTS.index("alpha")]
    e = entries(errors, k)
    last = e.argmax(-1)
    window = bank_capture(errors, k, rate) & ok.unsqueeze(-1)
    h = rec.outputs[..., OUTPUTS.index("h")]
    lost = (h[:, 0] - h.gather(1, k.clamp_min(0).unsqueeze(1)).squeeze(1)).double()
    n_ok = int(ok.sum())

    def med(x: torch.Tensor) -> float | None:  # interpolated, as harv evaluate's tables
        return float(x.double().quantile(0.5)) if x.numel() else None

    return {
        "aircraft": int(k.numel()),
        "recovered": n_ok,
        "altitude_lost_p50_ft": med(lost[ok]),
        "time_to_recover_p50_s": med(k[ok] * period),
        "met_last": {p: int((ok & (last == i)).sum()) for i, p in enumerate(PARTS)},
        "entry_p50_s": {p: med(e[ok, i] * period) for i, p in enumerate(PARTS)},
        "bank_capture_s_per_aircraft": float(window.sum()) * period / max(n_ok, 1),
        "bank_capture_rate_p50_rad_s": med(rate[window]),
        "bank_capture_alpha_p50_deg": med(torch.rad2deg(alpha[window])),
    }


def measure(
    controllers: list[str], scenario: str, n: int, seed: int, seconds: float
) -> tuple[dict, dict]:
    """Every controller's row, then the best known's where a bound of the batch is stored; and
    each one's ``(record, period, aircraft indices)`` for :func:`plot_aircraft`."""
    from ..controllers import controller_names, make_controller
    from ..evaluation.bounds import load_bound
    from ..evaluation.open_loop import OpenLoop
    from ..evaluation.scenarios import control_period_of, scenario_aircraft
    from ..evaluation.simulate import simulate

    aircraft = scenario_aircraft(scenario, n, seed=seed)
    rows, flights = {}, {}
    for spec, name in controller_names(controllers).items():
        ctrl = make_controller(spec)
        period = control_period_of(ctrl)
        rec = simulate(aircraft.env(seconds=seconds, period=period), ctrl)
        rows[name], flights[name] = summarize(rec, period), (rec, period, list(range(n)))
    bound = load_bound(aircraft.states)
    if bound is not None:
        own = torch.tensor([s.startswith("optimiser") for s in bound["source"]])
        idx = own.nonzero().flatten()
        period = float(bound["settings"]["config"]["period"])
        env = aircraft.env(idx, seconds=seconds, period=period)
        rec = simulate(env, OpenLoop(bound["commands"][idx], period))
        rows["best known"] = summarize(rec, period)
        flights["best known"] = (rec, period, idx.tolist())
    table = {"scenario": scenario, "n": n, "seed": seed, "seconds": seconds, "rows": rows}
    return table, flights


def plot_aircraft(flights: dict, i: int, path: Path, *, seconds: float = 12.0) -> Path:
    """One aircraft's bank, body rate, aileron and rudder under every controller that flew it
    (the first ``seconds`` after handover), with the recovered condition's bank and rate
    tolerances, to ``path`` (PNG)."""
    from ..dynamics.state import OUTPUTS
    from ..plotting import plt, save_figure

    if not any(i in rows for _rec, _period, rows in flights.values()):
        raise ValueError(f"no controller flew aircraft {i}")
    crit = RecoveryCriteria()
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for name, (rec, _period, rows) in flights.items():
        if i not in rows:
            continue
        j = rows.index(i)
        keep = (rec.t <= seconds) & rec.alive[j]
        t, y, u = rec.t[keep], rec.outputs[j, keep], rec.surfaces[j, keep]
        rate = y[:, [OUTPUTS.index(c) for c in "pqr"]].norm(dim=-1)
        axes[0].plot(t, torch.rad2deg(y[:, OUTPUTS.index("mu")]), label=name)
        axes[1].plot(t, rate, label=name)
        axes[2].plot(t, torch.rad2deg(u[:, 1]), label=name)
        axes[3].plot(t, torch.rad2deg(u[:, 2]), label=name)
    for v in (-1, 1):
        axes[0].axhline(v * torch.rad2deg(torch.tensor(crit.mu)), color="grey", lw=0.6, ls="--")
    axes[1].axhline(crit.rate, color="grey", lw=0.6, ls="--")
    labels = ("bank mu (deg)", "|omega| (rad/s)", "aileron (deg)", "rudder (deg)")
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time after handover (s)")
    return save_figure(fig, path, title=f"aircraft {i}: dashed, the recovered condition's bounds")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--controllers", default="smc,rl=docs/policies/smooth/seed0")
    p.add_argument("--scenario", default="departures", choices=("departures", "spins"))
    p.add_argument("-n", type=int, default=100)
    p.add_argument("--seed", type=int, default=2)
    p.add_argument("--seconds", type=float, default=40.0)
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--figure", type=Path, default=None, help="PNG of one aircraft's flights")
    p.add_argument("--aircraft", type=int, default=0, help="the aircraft --figure draws")
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args(argv)
    if a.n < 1 or not a.seconds > 0:
        p.error(f"-n must be >= 1 and --seconds > 0, got {a.n} and {a.seconds}")
    if not 0 <= a.aircraft < a.n:
        p.error(f"--aircraft must be in [0, {a.n - 1}] (-n {a.n}), got {a.aircraft}")
    from ..controllers import parse_controllers

    torch.set_num_threads(a.threads)
    out, flights = measure(parse_controllers(a.controllers), a.scenario, a.n, a.seed, a.seconds)
    print(f"{a.scenario}, {a.n} aircraft, --seed {a.seed}, {a.seconds:g} s")
    print(
        f"{'controller':<34} {'recovered':>9} {'ft p50':>7} {'s p50':>6}  "
        + " ".join(f"{'last ' + q:>10}" for q in PARTS)
        + "  entry p50 s (rate/alpha/beta/bank)  bank capture: s, rad/s p50, alpha deg p50"
    )
    for name, r in out["rows"].items():
        entry = "/".join("-" if v is None else f"{v:.1f}" for v in r["entry_p50_s"].values())
        rate, alpha = r["bank_capture_rate_p50_rad_s"], r["bank_capture_alpha_p50_deg"]
        print(
            f"{name:<34} {r['recovered']:>4}/{r['aircraft']:<4} "
            f"{r['altitude_lost_p50_ft'] or float('nan'):>7.0f} "
            f"{r['time_to_recover_p50_s'] or float('nan'):>6.2f}  "
            + " ".join(f"{r['met_last'][q]:>10}" for q in PARTS)
            + f"  {entry:>34}  {r['bank_capture_s_per_aircraft']:.2f}, "
            + ("-, -" if rate is None else f"{rate:.2f}, {alpha:.1f}")
        )
    if a.json:
        a.json.write_text(json.dumps(out, indent=2))
    if a.figure:
        print(f"figure: {plot_aircraft(flights, a.aircraft, a.figure)}")


if __name__ == "__main__":
    main()
