"""One batch scenario of ``harv evaluate`` (:func:`fly_batch`): every controller flown from the
same initial states, nominal or robust, summarised into ``<tag>.{json,md}`` and a success map,
with each controller's altitude lost ``x best known`` where ``harv optimal`` has bounded them.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import torch

from ..outputs import write_atomic
from .bounds import load_bound, ratio
from .figures import success_map
from .scenarios import (
    EVAL_DEPARTURES,
    EVAL_TARGET_ALPHA,
    EVAL_UPSETS,
    ROBUST_SPREAD,
    SPINS,
    control_period_of,
    states_env,
)
from .simulate import simulate
from .tables import PERCENTILES, fmt, percentiles, summarize_batch


def batch_markdown(summary: dict[str, dict], title: str) -> str:
    """The markdown table of a batch: one row per controller of :func:`summarize_batch`."""
    lines = [
        f"### {title}\n",
        "| controller | success | altitude lost p50 / p90 / p95 (ft) | "
        "time to recover p50 / p90 / p95 (s) | peak n_z p50 / p90 (g) | levelled off, "
        "bottom of pull-out p50 / p90 (ft lost) | total variation p50 / p90 (rad) | "
        "rate power above 1 Hz p50 / p90 | \\|du/dt\\| after recovery p50 / p90 (rad/s) | "
        "failures |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for name, s in summary.items():
        a, t, g = s["altitude_lost_ft"], s["time_to_recover_s"], s["peak_load_factor_g"]
        lines.append(
            f"| {name} | {s['success_rate'] * 100:.1f} % ({s['recovered']}/{s['n']}) | "
            + " / ".join(fmt(a[f"p{q}"], 0) for q in PERCENTILES)
            + " | "
            + " / ".join(fmt(t[f"p{q}"], 1) for q in PERCENTILES)
            + " | "
            + " / ".join(fmt(g[f"p{q}"], 2) for q in (50, 90))
            + " | "
            + f"{s['levelled_off']}: "
            + " / ".join(fmt(s["pullout_altitude_lost_ft"][f"p{q}"], 0) for q in (50, 90))
            + " | "
            + " / ".join(fmt(s["control_total_variation"][f"p{q}"], 1) for q in (50, 90))
            + " | "
            + " / ".join(_pct(s["control_hf_share"][f"p{q}"]) for q in (50, 90))
            + " | "
            + " / ".join(fmt(s["control_rate_after_recovery_rad_s"][f"p{q}"], 3) for q in (50, 90))
            + " | "
            + (", ".join(f"{k} {v}" for k, v in s["failures"].items() if v) or "-")
            + " |"
        )
    return "\n".join(lines) + "\n"


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{v * 100:.1f} %"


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


def fly_batch(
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
        # the whole flight, not stopped once every aircraft settled: chatter after the
        # recovery counts in the smoothness metrics
        rec = simulate(env, ctrl, progress=progress, desc=f"{tag} {cname}")
        m = rec.metrics()
        summary[cname] = summarize_batch(m, rec.end_reason.cpu())
        if bound is not None:
            summary[cname]["x_best_known"] = percentiles(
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
    md = batch_markdown(summary, title) + f"\n![{tag} success map]({png.name})\n"
    if bound is not None:
        meta["best_known_altitude_lost_ft"] = percentiles(bound["altitude_lost_ft"])
        md += bound_markdown(summary, bound)
    write_atomic(out / f"{tag}.json", json.dumps(meta, indent=2))
    write_atomic(out / f"{tag}.md", md)
    return meta, md


def bound_markdown(summary: dict, bound: dict) -> str:
    """The ``x best known`` line of a batch (median over aircraft both recovered)."""
    p50 = fmt(percentiles(bound["altitude_lost_ft"])["p50"], 0)
    parts = [f"{k} {fmt(s['x_best_known']['p50'])}" for k, s in summary.items()]
    return (
        f"\nBest known (`harv optimal`, {int(bound['recovered'].sum())} of "
        f"{bound['recovered'].numel()} bounded): altitude lost p50 {p50} ft; each "
        f"controller's altitude lost x best known, p50: {', '.join(parts)}\n"
    )


__all__ = ["batch_markdown", "bound_markdown", "fly_batch"]
