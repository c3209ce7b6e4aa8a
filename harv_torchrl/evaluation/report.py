"""``harv evaluate``: run controllers on the seed spin (and optionally the Monte-Carlo and
robustness sets) and write one report directory.

Layout of ``out``::

    index.md                       figures and tables, embedded
    metrics.{md,csv,json}          seed spin, one row / JSON object per controller
    fig3_V_alpha_beta.png ... fig6_de_da_dr.png, twelve_panel.png
    monte_carlo.{md,json}, success_map.png          box upsets (--monte-carlo N or --scenario box)
    robustness.{md,json}, success_map_robust.png    the box with --robustness
    <scenario>.{md,json}, success_map_<scenario>.png          --scenario departures|spins, or
                                                    --initial-states FILE (scenario "states")
    <scenario>_robust.{md,json}, success_map_<scenario>_robust.png   with --robustness
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import torch

from ..controllers import make_controller
from ..controllers.throttle import ThrottleProcedure
from ..envs.terms import Termination
from .bounds import load_bound, ratio
from .figures import paper_figures, success_map
from .metrics import METRIC_KEYS, json_safe
from .scenarios import (
    EVAL_DEPARTURES,
    EVAL_TARGET_ALPHA,
    EVAL_UPSETS,
    ROBUST_SPREAD,
    SCENARIOS,
    SPINS,
    control_period_of,
    load_initial_states,
    scenario_states,
    seed_aircraft,
    seed_env,
    states_env,
    throttle_of,
)
from .simulate import simulate

PERCENTILES: tuple[int, ...] = (50, 90, 95)


def _row(metrics: dict[str, torch.Tensor], i: int = 0) -> dict:
    out = {}
    for k in METRIC_KEYS:
        v = metrics[k][i]
        out[k] = bool(v) if k == "recovered" else float(v)
    return out


def _fmt(v, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return f"{v:,.{digits}f}"


def _write_seed_tables(rows: dict[str, dict], out: Path) -> list[Path]:
    keys = list(METRIC_KEYS)
    (out / "metrics.json").write_text(
        json.dumps({name: json_safe(row) for name, row in rows.items()}, indent=2)
    )
    with (out / "metrics.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["controller", *keys])
        for name, row in rows.items():
            safe = json_safe(row)
            w.writerow([name, *(safe[k] if safe[k] is not None else "" for k in keys)])
    head = (
        "| controller | recovered | time to recover (s) | altitude lost (ft) | bottom of "
        "pull-out, altitude lost (ft) | min altitude (ft) | peak \\|omega\\| (rad/s) | "
        "peak n_z (g) | effort (rad^2 s) | total variation "
        "(rad) | final alpha err (deg) | final beta (deg) | final mu err (deg) |\n"
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    )
    lines = []
    for name, r in rows.items():
        deg = 180 / math.pi
        lines.append(
            f"| {name} | {_fmt(r['recovered'])} | {_fmt(r['time_to_recover_s'])} | "
            f"{_fmt(r['altitude_lost_ft'], 0)} | {_fmt(r['pullout_altitude_lost_ft'], 0)} | "
            f"{_fmt(r['min_altitude_ft'], 0)} | "
            f"{_fmt(r['peak_rate_rad_s'])} | {_fmt(r['peak_load_factor_g'])} | "
            f"{_fmt(r['control_effort'])} | {_fmt(r['control_total_variation'])} | "
            f"{_fmt(r['final_alpha_err_rad'] * deg)} | {_fmt(r['final_beta_err_rad'] * deg)} | "
            f"{_fmt(r['final_mu_err_rad'] * deg)} |"
        )
    md = head + "\n".join(lines) + "\n"
    if any("x_best_known" in r for r in rows.values()):
        md += (
            "\nAltitude lost x best known (`harv optimal`): "
            + ", ".join(f"{k} {_fmt(r.get('x_best_known'))}" for k, r in rows.items())
            + "\n"
        )
    (out / "metrics.md").write_text(md)
    return [out / "metrics.json", out / "metrics.csv", out / "metrics.md"]


def _percentiles(x: torch.Tensor) -> dict[str, float | None]:
    x = x[torch.isfinite(x)].double()
    if x.numel() == 0:
        return {f"p{q}": None for q in PERCENTILES}
    return {f"p{q}": float(torch.quantile(x, q / 100)) for q in PERCENTILES}


def summarize_batch(
    metrics: dict[str, torch.Tensor], end_reason: torch.Tensor | None = None
) -> dict:
    """Success rate, percentiles (over the recovered aircraft) and, given the
    :class:`Termination` codes ``end_reason`` ``(N,)``, how the other aircraft failed
    (``failures``: envelope exits by reason, and ``not_recovered_in_time`` for those still
    flying at the end)."""
    rec = metrics["recovered"]
    failures = {}
    if end_reason is not None:
        bad = ~rec
        for code in Termination:
            if code != Termination.NONE:
                failures[code.name.lower()] = int((bad & (end_reason == int(code))).sum())
        failures["not_recovered_in_time"] = int((bad & (end_reason == 0)).sum())
    return {
        "n": int(rec.numel()),
        "recovered": int(rec.sum()),
        "success_rate": float(rec.double().mean()),
        "altitude_lost_ft": _percentiles(metrics["altitude_lost_ft"]),
        # the bottom of the pull-out: over the aircraft that levelled off after recovering
        "levelled_off": int(torch.isfinite(metrics["pullout_altitude_lost_ft"]).sum()),
        "pullout_altitude_lost_ft": _percentiles(metrics["pullout_altitude_lost_ft"]),
        "time_to_recover_s": _percentiles(metrics["time_to_recover_s"]),
        "min_altitude_ft": _percentiles(metrics["min_altitude_ft"]),
        "peak_load_factor_g": _percentiles(metrics["peak_load_factor_g"]),
        "failures": failures,
    }


def _mc_markdown(summary: dict[str, dict], title: str) -> str:
    lines = [
        f"### {title}\n",
        "| controller | success | altitude lost p50 / p90 / p95 (ft) | "
        "time to recover p50 / p90 / p95 (s) | peak n_z p50 / p90 (g) | levelled off, "
        "bottom of pull-out p50 / p90 (ft lost) | failures |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for name, s in summary.items():
        a, t, g = s["altitude_lost_ft"], s["time_to_recover_s"], s["peak_load_factor_g"]
        lines.append(
            f"| {name} | {s['success_rate'] * 100:.1f} % ({s['recovered']}/{s['n']}) | "
            + " / ".join(_fmt(a[f"p{q}"], 0) for q in PERCENTILES)
            + " | "
            + " / ".join(_fmt(t[f"p{q}"], 1) for q in PERCENTILES)
            + " | "
            + " / ".join(_fmt(g[f"p{q}"], 2) for q in (50, 90))
            + " | "
            + f"{s['levelled_off']}: "
            + " / ".join(_fmt(s["pullout_altitude_lost_ft"][f"p{q}"], 0) for q in (50, 90))
            + " | "
            + (", ".join(f"{k} {v}" for k, v in s["failures"].items() if v) or "-")
            + " |"
        )
    return "\n".join(lines) + "\n"


def _describe(name: str) -> tuple[str, dict]:
    if name == "box":
        return (
            "Monte-Carlo: held-out box upsets (EVAL_UPSETS)",
            {"upsets": {k: list(v) for k, v in EVAL_UPSETS.__dict__.items()}},
        )
    if name == "departures":
        return (
            "Held-out departures (EVAL_DEPARTURES)",
            {"departures": dataclasses.asdict(EVAL_DEPARTURES)},
        )
    if name == "spins":
        return "Held-out developed spins (SPINS)", {"departures": dataclasses.asdict(SPINS)}
    return "Initial states from a file", {}


def _batch(
    controllers: dict,
    name: str,
    states: torch.Tensor,
    surfaces: torch.Tensor,
    *,
    seed: int,
    seconds: float,
    robust: bool,
    progress: bool,
    out: Path,
    source: str | None = None,
    throttle: bool = False,
) -> tuple[dict, str]:
    """Fly every controller from the same ``states`` and write ``<tag>.{json,md}`` + a map."""
    stem = "monte_carlo" if name == "box" else name
    tag = ("robustness" if name == "box" else f"{stem}_robust") if robust else stem
    summary, recovered, initial = {}, {}, None
    n = states.shape[0]
    bound = None if robust else load_bound(states)
    for cname, ctrl in controllers.items():
        env = states_env(
            states,
            surfaces,
            seconds=seconds,
            robust=robust,
            seed=seed,
            control_period=control_period_of(ctrl),
            throttle=throttle,
        )
        rec = simulate(env, ctrl, stop_when_settled=True, progress=progress, desc=f"{tag} {cname}")
        m = rec.metrics()
        summary[cname] = summarize_batch(m, rec.end_reason.cpu())
        if bound is not None:
            summary[cname]["x_best_known"] = _percentiles(
                ratio(m["altitude_lost_ft"].cpu().double(), bound["altitude_lost_ft"])
            )
        recovered[cname] = m["recovered"].cpu()
        initial = rec.initial.cpu()
    title, what = _describe(name)
    if robust:
        title += "; +/-20 % derivatives, mass, inertia; rate-limited actuators"
    png_name = (
        ("success_map_robust.png" if robust else "success_map.png")
        if name == "box"
        else f"success_map_{tag}.png"
    )
    png = success_map(initial, recovered, out / png_name, title=f"{title}, N = {n}, seed {seed}")
    meta = {
        "scenario": name,
        "n": n,
        "seed": seed,
        "seconds": seconds,
        "target_alpha_rad": EVAL_TARGET_ALPHA,
        **what,
        "param_spread": ROBUST_SPREAD if robust else None,
        "actuator": "rate_limited" if robust else "ideal",
        "throttle": throttle,
        "controllers": summary,
    }
    if source is not None:
        meta["initial_states"] = source
    (out / f"{tag}.json").write_text(json.dumps(meta, indent=2))
    md = _mc_markdown(summary, title) + f"\n![{tag} success map]({png.name})\n"
    if bound is not None:
        meta["best_known_altitude_lost_ft"] = _percentiles(bound["altitude_lost_ft"])
        md += _bound_markdown(summary, bound)
    (out / f"{tag}.md").write_text(md)
    return meta, md


def _bound_markdown(summary: dict, bound: dict) -> str:
    """The ``x best known`` line of a batch (median over aircraft both recovered)."""
    p50 = _fmt(_percentiles(bound["altitude_lost_ft"])["p50"], 0)
    parts = [f"{k} {_fmt(s['x_best_known']['p50'])}" for k, s in summary.items()]
    return (
        f"\nBest known (`harv optimal`, {int(bound['recovered'].sum())} of "
        f"{bound['recovered'].numel()} bounded): altitude lost p50 {p50} ft; each "
        f"controller's altitude lost x best known, p50: {', '.join(parts)}\n"
    )


def parse_scenarios(text: str) -> list[str]:
    """``"seed,departures"`` -> ``["seed", "departures"]``; unknown names are an error."""
    names = [s.strip() for s in str(text).split(",") if s.strip()]
    bad = [s for s in names if s not in SCENARIOS]
    if not names or bad:
        raise ValueError(
            f"--scenario {text!r}: unknown {bad or 'empty'}; choose from {', '.join(SCENARIOS)}"
        )
    return list(dict.fromkeys(names))


#: Most aircraft one batch scenario flies (memory: a 90 s record is ~100 kB an aircraft).
MAX_AIRCRAFT: int = 20_000
#: Longest flight after handover, s.
MAX_SECONDS: float = 600.0


def run_evaluation(
    controllers: list[str],
    out: str | Path,
    *,
    seconds: float = 90.0,
    monte_carlo: int = 0,
    seed: int = 0,
    robustness: bool = False,
    mc_seconds: float | None = None,
    progress: bool = True,
    scenarios: list[str] | None = None,
    n: int = 1000,
    initial_states: str | Path | None = None,
    throttle: bool = False,
) -> dict:
    """Build the controllers (bad names and paths fail here, before any flight), run them and
    write the report into ``out``.

    ``scenarios`` (default ``["seed"]``, plus ``"box"`` when ``monte_carlo`` > 0): the seed
    spin gives the figures and the per-controller table; each batch scenario (``departures``,
    ``spins``, ``box``) flies ``n`` aircraft (``monte_carlo`` for ``box`` when given), and
    ``initial_states`` a user file of states. ``robustness`` adds the robust variant of every
    batch scenario (the box alone, with 1,000 aircraft, when no batch scenario is named).
    ``throttle``: every aircraft has the throttle (``env.throttle``); controllers that command
    surfaces only fly the recovery procedure's throttle (:class:`ThrottleProcedure`: idle, then
    military power once recovered). It is on anyway when a policy was trained with it.
    Returns ``{"seed": rows, "<tag>": summary, ...}`` (tags as the files: ``monte_carlo``,
    ``robustness``, ``departures``, ``departures_robust``, ..., ``states``)."""
    if not 0 < seconds <= MAX_SECONDS:
        raise ValueError(f"--seconds must be in (0, {MAX_SECONDS:g}], got {seconds}")
    if mc_seconds is not None and not 0 < mc_seconds <= MAX_SECONDS:
        raise ValueError(f"--mc-seconds must be in (0, {MAX_SECONDS:g}], got {mc_seconds}")
    if not 0 <= monte_carlo <= MAX_AIRCRAFT:
        raise ValueError(f"--monte-carlo must be in [0, {MAX_AIRCRAFT}], got {monte_carlo}")
    if not 1 <= n <= MAX_AIRCRAFT:
        raise ValueError(f"-n must be in [1, {MAX_AIRCRAFT}] aircraft, got {n}")
    scenarios = list(["seed"] if scenarios is None else scenarios)
    if not scenarios and initial_states is None and not monte_carlo and not robustness:
        raise ValueError("nothing to evaluate: name a --scenario or --initial-states")
    if monte_carlo and "box" not in scenarios:
        scenarios.append("box")
    user_states = load_initial_states(initial_states) if initial_states is not None else None
    if not controllers:
        raise ValueError("no controllers given; e.g. --controllers smc,pare")
    built = {spec: make_controller(spec) for spec in controllers}
    names = {spec: (spec if not spec.startswith("rl=") else "rl") for spec in controllers}
    if len(set(names.values())) < len(names):
        names = {spec: spec for spec in controllers}
    built = {names[s]: c for s, c in built.items()}
    throttle = throttle or any(throttle_of(c) for c in built.values())
    if throttle:
        built = {k: (c if throttle_of(c) else ThrottleProcedure(c)) for k, c in built.items()}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)

    result: dict = {}
    sections = [
        "# Recovery benchmark\n",
        f"Controllers: {', '.join(f'`{s}`' for s in controllers)}; alpha_d = "
        f"{EVAL_TARGET_ALPHA} rad for every aircraft.\n",
    ]
    if "seed" in scenarios:
        rows, trajs = {}, {}
        for name, ctrl in built.items():
            env = seed_env(
                seconds=seconds, control_period=control_period_of(ctrl), throttle=throttle
            )
            rec = simulate(env, ctrl, progress=progress, desc=f"seed {name}")
            rows[name] = _row(rec.metrics())
            trajs[name] = rec.trajectory(0)
        figs = paper_figures(
            trajs, out, targets={"alpha": EVAL_TARGET_ALPHA, "beta": 0.0, "mu": 0.0}
        )
        bound = load_bound(seed_aircraft().states)
        if bound is not None:
            best = bound["altitude_lost_ft"][:1]
            for row in rows.values():
                lost = torch.tensor([row["altitude_lost_ft"]], dtype=torch.float64)
                row["x_best_known"] = float(ratio(lost, best)[0])
            result["seed_best_known_ft"] = float(best[0])
        _write_seed_tables(rows, out)
        result["seed"] = rows
        sections += [
            f"Seed spin: s0 at 15,000 ft, 30 s pro-spin hold, handover, "
            f"{seconds:g} s after handover.\n",
            "## Seed spin metrics\n",
            (out / "metrics.md").read_text(),
            "\n(also [metrics.csv](metrics.csv), [metrics.json](metrics.json))\n",
            "## Figures (paper figures 3-6)\n",
        ]
        sections += [f"![{p.stem}]({p.name})\n" for p in figs]
    mc_s = mc_seconds if mc_seconds is not None else seconds
    batches = [s for s in scenarios if s != "seed"]
    if robustness and not batches and user_states is None:
        batches = ["box"]
    jobs = []
    for name in batches:
        size = monte_carlo if (name == "box" and monte_carlo) else n
        states, surfaces = scenario_states(name, size, seed=seed)
        jobs.append((name, states, surfaces, None))
    if user_states is not None:
        jobs.append(("states", user_states, None, str(initial_states)))
    if jobs:
        sections.append("## Batch scenarios\n")
    for name, states, surfaces, source in jobs:
        # The box alone under --robustness (no --monte-carlo, no --scenario box) is the
        # robust variant only, as before; every other scenario is flown nominal, then robust.
        robust_only = name == "box" and not monte_carlo and "box" not in scenarios
        for robust in [True] if robust_only else [False, True] if robustness else [False]:
            tag = (
                ("robustness" if name == "box" else f"{name}_robust")
                if robust
                else ("monte_carlo" if name == "box" else name)
            )
            result[tag], md = _batch(
                built,
                name,
                states,
                surfaces,
                seed=seed,
                seconds=mc_s,
                robust=robust,
                progress=progress,
                out=out,
                source=source,
                throttle=throttle,
            )
            sections.append(md)
    (out / "index.md").write_text("\n".join(sections))
    return result
