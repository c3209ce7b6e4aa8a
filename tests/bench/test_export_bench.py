"""``python -m harv_torchrl.bench export`` measures every runtime on the shipped policy
(timings are the benchmark's to report, not asserted)."""

from __future__ import annotations

import math
from pathlib import Path

from harv_torchrl.bench.__main__ import build_parser
from harv_torchrl.bench.export import bench_export


def test_export_bench_times_eager_export_torchscript_and_onnx():
    shipped = Path(__file__).resolve().parents[2] / "docs" / "policies" / "generalist"
    r = bench_export(str(shipped), calls=5, repeats=1)
    assert set(r["us_per_call"]) == {
        "eager (TensorDict policy)",
        "torch.export (harv export)",
        "TorchScript",
        "ONNX Runtime",
    }
    assert all(v is not None and math.isfinite(v) and v > 0 for v in r["us_per_call"].values())
    args = build_parser().parse_args(["export", "--calls", "7"])
    assert args.calls == 7 and args.policy == "docs/policies/generalist"
