"""``harv evaluate``: run controllers on the seed spin (and optionally the Monte-Carlo and
robustness sets) and write one report directory.

Layout of ``out``::

    index.md                       figures and tables, embedded
    metrics.{md,csv,json}          seed spin, one row / JSON object per controller
    fig3_V_alpha_beta.png ... fig6_de_da_dr.png, twelve_panel.png
    monte_carlo.{md,json}, success_map.png                         (--monte-carlo N)
    robustness.{md,json}, success_map_robust.png                   (--robustness)
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import torch

from ..controllers import make_controller
from ..envs.terms import Termination
from ..training.evaluation import EVAL_TARGET_ALPHA
from .figures import paper_figures, success_map
from .metrics import METRIC_KEYS
from .scenarios import EVAL_UPSETS, ROBUST_SPREAD, control_period_of, monte_carlo_env, seed_env
from .simulate import simulate

PERCENTILES: tuple[int, ...] = (50, 90, 95)


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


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
    (out / "metrics.json").write_text(json.dumps(
        {name: {k: _clean(v) for k, v in row.items()} for name, row in rows.items()}, indent=2))
    with (out / "metrics.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["controller", *keys])
        for name, row in rows.items():
            w.writerow([name, *(_clean(row[k]) if row[k] is not None else "" for k in keys)])
    head = ("| controller | recovered | time to recover (s) | altitude lost (ft) | min altitude "
            "(ft) | peak \\|omega\\| (rad/s) | peak n_z (g) | effort (rad^2 s) | total variation "
            "(rad) | final alpha err (deg) | final beta (deg) | final mu err (deg) |\n"
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n")
    lines = []
    for name, r in rows.items():
        deg = 180 / math.pi
        lines.append(
            f"| {name} | {_fmt(r['recovered'])} | {_fmt(r['time_to_recover_s'])} | "
            f"{_fmt(r['altitude_lost_ft'], 0)} | {_fmt(r['min_altitude_ft'], 0)} | "
            f"{_fmt(r['peak_rate_rad_s'])} | {_fmt(r['peak_load_factor_g'])} | "
            f"{_fmt(r['control_effort'])} | {_fmt(r['control_total_variation'])} | "
            f"{_fmt(r['final_alpha_err_rad'] * deg)} | {_fmt(r['final_beta_err_rad'] * deg)} | "
            f"{_fmt(r['final_mu_err_rad'] * deg)} |")
    md = head + "\n".join(lines) + "\n"
    (out / "metrics.md").write_text(md)
    return [out / "metrics.json", out / "metrics.csv", out / "metrics.md"]


def _percentiles(x: torch.Tensor) -> dict[str, float | None]:
    x = x[torch.isfinite(x)].double()
    if x.numel() == 0:
        return {f"p{q}": None for q in PERCENTILES}
    return {f"p{q}": float(torch.quantile(x, q / 100)) for q in PERCENTILES}


def summarize_batch(metrics: dict[str, torch.Tensor],
                    end_reason: torch.Tensor | None = None) -> dict:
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
        "n": int(rec.numel()), "recovered": int(rec.sum()),
        "success_rate": float(rec.double().mean()),
        "altitude_lost_ft": _percentiles(metrics["altitude_lost_ft"]),
        "time_to_recover_s": _percentiles(metrics["time_to_recover_s"]),
        "min_altitude_ft": _percentiles(metrics["min_altitude_ft"]),
        "peak_load_factor_g": _percentiles(metrics["peak_load_factor_g"]),
        "failures": failures,
    }


def _mc_markdown(summary: dict[str, dict], title: str) -> str:
    lines = [f"### {title}\n", "| controller | success | altitude lost p50 / p90 / p95 (ft) | "
             "time to recover p50 / p90 / p95 (s) | failures |", "|---|---:|---:|---:|---|"]
    for name, s in summary.items():
        a, t = s["altitude_lost_ft"], s["time_to_recover_s"]
        lines.append(
            f"| {name} | {s['success_rate'] * 100:.1f} % ({s['recovered']}/{s['n']}) | "
            + " / ".join(_fmt(a[f'p{q}'], 0) for q in PERCENTILES) + " | "
            + " / ".join(_fmt(t[f'p{q}'], 1) for q in PERCENTILES) + " | "
            + (", ".join(f"{k} {v}" for k, v in s["failures"].items() if v) or "-") + " |")
    return "\n".join(lines) + "\n"


def _monte_carlo(controllers: dict, n: int, *, seed: int, seconds: float, robust: bool,
                 progress: bool, out: Path) -> tuple[dict, str]:
    tag = "robustness" if robust else "monte_carlo"
    summary, recovered, initial = {}, {}, None
    for name, ctrl in controllers.items():
        env = monte_carlo_env(n, seed=seed, seconds=seconds, robust=robust,
                              control_period=control_period_of(ctrl))
        rec = simulate(env, ctrl, stop_when_settled=True, progress=progress,
                       desc=f"{tag} {name}")
        m = rec.metrics()
        summary[name] = summarize_batch(m, rec.end_reason.cpu())
        recovered[name] = m["recovered"].cpu()
        initial = rec.initial.cpu()
    title = ("Robustness: +/-20 % derivatives, mass, inertia; rate-limited actuators"
             if robust else "Monte-Carlo: held-out upsets (EVAL_UPSETS)")
    png = success_map(initial, recovered,
                      out / ("success_map_robust.png" if robust else "success_map.png"),
                      title=f"{title}, N = {n}, seed {seed}")
    meta = {"n": n, "seed": seed, "seconds": seconds, "target_alpha_rad": EVAL_TARGET_ALPHA,
            "upsets": {k: list(v) for k, v in EVAL_UPSETS.__dict__.items()},
            "param_spread": ROBUST_SPREAD if robust else None,
            "actuator": "rate_limited" if robust else "ideal", "controllers": summary}
    (out / f"{tag}.json").write_text(json.dumps(meta, indent=2))
    md = _mc_markdown(summary, title) + f"\n![{tag} success map]({png.name})\n"
    (out / f"{tag}.md").write_text(md)
    return meta, md


def run_evaluation(controllers: list[str], out: str | Path, *, seconds: float = 90.0,
                   monte_carlo: int = 0, seed: int = 0, robustness: bool = False,
                   mc_seconds: float | None = None, progress: bool = True) -> dict:
    """Build the controllers (bad names and paths fail here, before any flight), run them and
    write the report into ``out``; returns ``{"seed": rows, "monte_carlo": .., "robustness": ..}``.
    ``--robustness`` uses the Monte-Carlo size (``monte_carlo`` aircraft, or 1,000 if 0)."""
    if seconds <= 0:
        raise ValueError(f"--seconds must be > 0, got {seconds}")
    if monte_carlo < 0:
        raise ValueError(f"--monte-carlo must be >= 0, got {monte_carlo}")
    if not controllers:
        raise ValueError("no controllers given; e.g. --controllers smc,pare")
    built = {spec: make_controller(spec) for spec in controllers}
    names = {spec: (spec if not spec.startswith("rl=") else "rl") for spec in controllers}
    if len(set(names.values())) < len(names):
        names = {spec: spec for spec in controllers}
    built = {names[s]: c for s, c in built.items()}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)

    rows, trajs = {}, {}
    for name, ctrl in built.items():
        env = seed_env(seconds=seconds, control_period=control_period_of(ctrl))
        rec = simulate(env, ctrl, progress=progress, desc=f"seed {name}")
        rows[name] = _row(rec.metrics())
        trajs[name] = rec.trajectory(0)
    figs = paper_figures(trajs, out, targets={"alpha": EVAL_TARGET_ALPHA, "beta": 0.0, "mu": 0.0})
    _write_seed_tables(rows, out)
    result = {"seed": rows}
    sections = ["# Recovery benchmark\n",
                f"Controllers: {', '.join(f'`{s}`' for s in controllers)}. Seed spin: s0 at "
                f"15,000 ft, 30 s pro-spin hold, handover, alpha_d = {EVAL_TARGET_ALPHA} rad, "
                f"{seconds:g} s after handover.\n", "## Seed spin metrics\n",
                (out / "metrics.md").read_text(), "\n(also [metrics.csv](metrics.csv), "
                "[metrics.json](metrics.json))\n", "## Figures (paper figures 3-6)\n"]
    sections += [f"![{p.stem}]({p.name})\n" for p in figs]
    mc_s = mc_seconds if mc_seconds is not None else seconds
    if monte_carlo or robustness:
        n = monte_carlo or 1000
        sections.append("## Monte-Carlo generalisation\n")
        if monte_carlo:
            result["monte_carlo"], md = _monte_carlo(built, n, seed=seed, seconds=mc_s,
                                                     robust=False, progress=progress, out=out)
            sections.append(md)
        if robustness:
            result["robustness"], md = _monte_carlo(built, n, seed=seed, seconds=mc_s,
                                                    robust=True, progress=progress, out=out)
            sections.append(md)
    (out / "index.md").write_text("\n".join(sections))
    return result
