"""The tables of ``harv evaluate``: the seed spin's per-controller rows
(``metrics.{md,csv,json}``, :func:`write_seed_tables`) and a batch scenario's summary
(:func:`summarize_batch`: success rate, percentiles, how the others failed), which the trainer's
periodic evaluation also reports.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import torch

from ..envs.terms import Termination
from ..outputs import write_atomic
from .metrics import METRIC_KEYS, json_safe

#: Percentiles of every batch summary (``p50``, ``p90``, ``p95``).
PERCENTILES: tuple[int, ...] = (50, 90, 95)
#: The smoothness metrics a batch summary gives percentiles of, over every aircraft flown
#: (:mod:`.metrics`: total variation, share of surface-rate power above 1 Hz, mean surface rate
#: after the recovery, which only recovered aircraft have).
SMOOTHNESS_KEYS: tuple[str, ...] = (
    "control_total_variation",
    "control_hf_share",
    "control_rate_after_recovery_rad_s",
)


def metric_row(metrics: dict[str, torch.Tensor], i: int = 0) -> dict:
    """Aircraft ``i``'s :data:`METRIC_KEYS` as plain floats (``recovered`` a bool)."""
    out = {}
    for k in METRIC_KEYS:
        v = metrics[k][i]
        out[k] = bool(v) if k == "recovered" else float(v)
    return out


def fmt(v, digits: int = 2) -> str:
    """A table cell: ``-`` for None or non-finite, yes/no for a bool, else ``digits`` decimals."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return f"{v:,.{digits}f}"


def write_seed_tables(rows: dict[str, dict], out: Path) -> list[Path]:
    """Write the seed spin's ``metrics.{json,csv,md}`` (one row per controller) into ``out``."""
    keys = list(METRIC_KEYS)
    write_atomic(
        out / "metrics.json",
        json.dumps({name: json_safe(row) for name, row in rows.items()}, indent=2),
    )
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(["controller", *keys])
    for name, row in rows.items():
        safe = json_safe(row)
        w.writerow([name, *(safe[k] if safe[k] is not None else "" for k in keys)])
    write_atomic(out / "metrics.csv", buf.getvalue())
    head = (
        "| controller | recovered | time to recover (s) | altitude lost (ft) | bottom of "
        "pull-out, altitude lost (ft) | min altitude (ft) | peak \\|omega\\| (rad/s) | "
        "peak n_z (g) | effort (rad^2 s) | total variation (rad) | rate power above 1 Hz | "
        "\\|du/dt\\| after recovery (rad/s) | final alpha err (deg) | final beta (deg) | "
        "final mu err (deg) |\n"
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    )
    lines = []
    for name, r in rows.items():
        deg = 180 / math.pi
        lines.append(
            f"| {name} | {fmt(r['recovered'])} | {fmt(r['time_to_recover_s'])} | "
            f"{fmt(r['altitude_lost_ft'], 0)} | {fmt(r['pullout_altitude_lost_ft'], 0)} | "
            f"{fmt(r['min_altitude_ft'], 0)} | "
            f"{fmt(r['peak_rate_rad_s'])} | {fmt(r['peak_load_factor_g'])} | "
            f"{fmt(r['control_effort'])} | {fmt(r['control_total_variation'])} | "
            f"{fmt(r['control_hf_share'] * 100, 1)} % | "
            f"{fmt(r['control_rate_after_recovery_rad_s'], 3)} | "
            f"{fmt(r['final_alpha_err_rad'] * deg)} | {fmt(r['final_beta_err_rad'] * deg)} | "
            f"{fmt(r['final_mu_err_rad'] * deg)} |"
        )
    md = head + "\n".join(lines) + "\n"
    if any("x_best_known" in r for r in rows.values()):
        md += (
            "\nAltitude lost x best known (`harv optimal`): "
            + ", ".join(f"{k} {fmt(r.get('x_best_known'))}" for k, r in rows.items())
            + "\n"
        )
    write_atomic(out / "metrics.md", md)
    return [out / "metrics.json", out / "metrics.csv", out / "metrics.md"]


def percentiles(x: torch.Tensor) -> dict[str, float | None]:
    """:data:`PERCENTILES` of the finite entries of ``x`` (None each when there are none)."""
    x = x[torch.isfinite(x)].double()
    if x.numel() == 0:
        return {f"p{q}": None for q in PERCENTILES}
    return {f"p{q}": float(torch.quantile(x, q / 100)) for q in PERCENTILES}


def summarize_batch(
    metrics: dict[str, torch.Tensor], end_reason: torch.Tensor | None = None
) -> dict:
    """Success rate, percentiles (altitude and time over the recovered aircraft, smoothness
    :data:`SMOOTHNESS_KEYS` over every aircraft) and, given the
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
        "altitude_lost_ft": percentiles(metrics["altitude_lost_ft"]),
        # the bottom of the pull-out: over the aircraft that levelled off after recovering
        "levelled_off": int(torch.isfinite(metrics["pullout_altitude_lost_ft"]).sum()),
        "pullout_altitude_lost_ft": percentiles(metrics["pullout_altitude_lost_ft"]),
        "time_to_recover_s": percentiles(metrics["time_to_recover_s"]),
        "min_altitude_ft": percentiles(metrics["min_altitude_ft"]),
        "peak_load_factor_g": percentiles(metrics["peak_load_factor_g"]),
        # smoothness, over every aircraft's whole flight (after the recovery too)
        **{k: percentiles(metrics[k]) for k in SMOOTHNESS_KEYS},
        "failures": failures,
    }


__all__ = [
    "PERCENTILES",
    "SMOOTHNESS_KEYS",
    "fmt",
    "metric_row",
    "percentiles",
    "summarize_batch",
    "write_seed_tables",
]
