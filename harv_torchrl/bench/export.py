"""``python -m harv_torchrl.bench export``: latency of one control step at batch 1 on one CPU
thread, for the policy as the evaluation runs it (eager, TensorDict in and out), the TorchScript
file and the ONNX file run by onnxruntime (``harv export``). Each is timed over ``--calls`` calls
after a warm-up; the median of ``--repeats`` such runs is reported, in microseconds, with the
share of a 20 Hz (0.05 s) control loop it takes."""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import torch

from .common import cpu_model


def _time(fn, calls: int, repeats: int) -> float:
    for _ in range(min(200, calls)):
        fn()
    runs = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(calls):
            fn()
        runs.append((time.perf_counter() - t) / calls * 1e6)
    return statistics.median(runs)


def bench_export(policy: str, calls: int = 3000, repeats: int = 5) -> dict:
    from tensordict import TensorDict

    from ..controllers import make_controller
    from ..training.export import export

    torch.set_num_threads(1)
    ctrl = make_controller(f"rl={policy}")
    n_obs = ctrl.n_obs
    obs = torch.zeros(1, n_obs)
    obs[0, 0], obs[0, 1], obs[0, 8] = 300.0, 0.5, 0.3
    td = TensorDict(
        {"observation": obs, "time": torch.ones(1, 1), "prev_action": torch.zeros(1, 3)},
        batch_size=[1],
    )
    if ctrl.action != "position":  # the exported network reads the last command too (zeros)
        obs = torch.cat((obs, torch.zeros(1, 3)), -1)
    rows = {}
    with torch.no_grad():
        rows["eager (TensorDict policy)"] = _time(lambda: ctrl(td.clone(False)), calls, repeats)
        with tempfile.TemporaryDirectory() as tmp:
            program = torch.export.load(str(export(policy, "export", Path(tmp) / "p.pt2")))
            module = program.module()
            rows["torch.export (harv export)"] = _time(lambda: module(obs), calls, repeats)
            ts = torch.jit.load(str(export(policy, "torchscript", Path(tmp) / "p.pt")))
            rows["TorchScript"] = _time(lambda: ts(obs), calls, repeats)
            try:
                import onnxruntime as ort
            except ImportError:
                rows["ONNX Runtime"] = None
            else:
                so = ort.SessionOptions()
                so.intra_op_num_threads = so.inter_op_num_threads = 1
                sess = ort.InferenceSession(
                    str(export(policy, "onnx", Path(tmp) / "p.onnx")),
                    so,
                    providers=["CPUExecutionProvider"],
                )
                x = obs.numpy()
                rows["ONNX Runtime"] = _time(
                    lambda: sess.run(None, {"observation": x}), calls, repeats
                )
    return {
        "policy": policy,
        "cpu": cpu_model(),
        "threads": 1,
        "batch": 1,
        "calls": calls,
        "repeats": repeats,
        "us_per_call": rows,
    }


def run_export(args: argparse.Namespace) -> None:
    result = bench_export(args.policy, args.calls, args.repeats)
    print(
        f"policy {result['policy']}, {result['cpu']}, 1 thread, batch 1, median of "
        f"{args.repeats} x {args.calls} calls"
    )
    print(f"{'':28}{'us/call':>10}{'20 Hz loop share':>18}")
    for name, us in result["us_per_call"].items():
        share = "-" if us is None else f"{us * 1e-6 / 0.05 * 100:.3f} %"
        print(f"{name:28}{'-' if us is None else f'{us:.1f}':>10}{share:>18}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")


def add_export_parser(sub) -> None:
    p = sub.add_parser("export", help="control-step latency: eager vs TorchScript vs ONNX")
    p.add_argument("--policy", default="docs/policies/generalist", help="run dir or policy.pt")
    p.add_argument("--calls", type=int, default=3000)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--json", type=Path, help="also write the results here")
    p.set_defaults(func=run_export)
