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


def _metrics(path: Path) -> dict:
    """A run's ``metrics.json`` as a dict; anything else is a ``ValueError`` naming the file."""
    try:
        m = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{str(path)!r} is not readable JSON: {err}") from None
    if not isinstance(m, dict):
        raise ValueError(
            f"{str(path)!r} holds a JSON {type(m).__name__}, not an object of metrics "
            "(a run's metrics.json)"
        )
    return m


def collect(root: str | Path) -> list[dict]:
    """Rows for every run directory under ``root`` holding a ``metrics.json``."""
    root = Path(root)
    if not root.is_dir():
        raise ValueError(f"{str(root)!r} is not a directory")
    rows = []
    for metrics in sorted(root.rglob("metrics.json")):
        run = metrics.parent
        m = _metrics(metrics)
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
    from ..outputs import check_output_dir, text_writer, write_atomic

    root = check_output_dir(root, "summarize directory")
    keys = list(rows[0])

    def table(fh) -> None:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)

    write_atomic(root / "summary.csv", text_writer(table))
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(_fmt(r[k]) for k in keys) + " |" for r in rows]
    md = "\n".join(lines) + "\n"
    write_atomic(root / "summary.md", md)
    return root / "summary.csv", root / "summary.md", md
