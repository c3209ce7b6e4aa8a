"""``python -m harv_torchrl.bench simulate`` flies each controller through ``env.step`` and on
the fast path, and reports both (the timings are the benchmark's to report, not asserted)."""

from __future__ import annotations

import json
import math

import pytest

from harv_torchrl.bench.__main__ import main


def test_simulate_bench_flies_both_paths_per_controller(tmp_path, capsys):
    out = tmp_path / "sim.json"
    main(["simulate", "--seconds", "1", "--controllers", "neutral,pare", "--json", str(out)])
    result = json.loads(out.read_text())
    assert [r["controller"] for r in result["rows"]] == ["neutral", "pare"]
    for row in result["rows"]:
        a, b = row["env_step"], row["fast"]
        assert a["steps"] == b["steps"] == 20  # 1 s at the seed spin's 0.05 s period
        assert all(math.isfinite(v["wall_s"]) and v["wall_s"] > 0 for v in (a, b))
        assert row["speedup"] == pytest.approx(a["wall_s"] / b["wall_s"])
    table = capsys.readouterr().out
    assert "| neutral | 20 |" in table and "| pare | 20 |" in table


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--seconds", "0"], "--seconds must be in (0, 600], got 0.0"),
        (["--controllers", ","], "--controllers is empty"),
        (["--threads", "0"], "--threads must be >= 1, got 0"),
        (["--controllers", "pare,bogus"], "unknown controller 'bogus'"),
        (["--controllers", "rl=/nonexistent/run"], "/nonexistent/run"),
    ],
)
def test_bad_arguments_name_the_value(argv, message):
    with pytest.raises(SystemExit, match=message.replace("(", r"\(").replace("]", r"\]")):
        main(["simulate", *argv])
