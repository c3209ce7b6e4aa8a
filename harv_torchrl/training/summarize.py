"""``harv summarize <multirun dir>``: one row per run -- its overrides and final eval metrics."""

from __future__ import annotations

import csv
import json
from pathlib import Path

COLUMNS = (
    "recovered",
    "time_to_recover_s",
    "altitude_lost_ft",
    "min_altitude_ft",
    "peak_rate_rad_s",
    "final_alpha_err_rad",
    "validation_success_rate",
    "validation_altitude_lost_p50_ft",
    "frames",
)


def _overrides(run: Path) -> str:
    path = run / ".hydra" / "overrides.yaml"
    if not path.exists():
        return ""
    items = [ln.strip()[2:] for ln in path.read_text().splitlines() if ln.strip().startswith("- ")]
    return " ".join(i for i in items if not i.startswith(("hydra.", "progress=")))


def collect(root: str | Path) -> list[dict]:
    """Rows for every run directory under ``root`` holding a ``metrics.json``."""
    root = Path(root)
    if not root.is_dir():
        raise ValueError(f"{str(root)!r} is not a directory")
    rows = []
    for metrics in sorted(root.rglob("metrics.json")):
        run = metrics.parent
        m = json.loads(metrics.read_text())
        rows.append(
            {
                "run": str(run.relative_to(root)) or ".",
                "overrides": _overrides(run),
                **{k: m.get(k) for k in COLUMNS},
            }
        )
    if not rows:
        raise ValueError(f"no runs with metrics.json under {str(root)!r}")
    return rows


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "" if v is None else str(v)


def write(rows: list[dict], root: str | Path) -> tuple[Path, Path, str]:
    """Write ``summary.csv`` and ``summary.md`` into ``root``; return the paths and markdown."""
    root = Path(root)
    keys = list(rows[0])
    with (root / "summary.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(_fmt(r[k]) for k in keys) + " |" for r in rows]
    md = "\n".join(lines) + "\n"
    (root / "summary.md").write_text(md)
    return root / "summary.csv", root / "summary.md", md
