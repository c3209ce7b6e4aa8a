"""The GPU path end to end, for a machine with CUDA: ``python scripts/gpu_check.py [--out DIR]``.

1. The env at large N: control steps per second of ``HarvSpinEnv`` (random commands, box
   upsets) on the GPU at N = 4,096 and 16,384, eager and with ``compile_plant``, beside the
   CPU at N = 4,096, in one run (ratios, not absolute claims).
2. A short training run: ``python train.py device=cuda`` for ``--frames`` frames (default
   500,000) with the default configuration otherwise, into ``DIR/train``.
3. An evaluation: that run's policy and the SMC flown on 200 held-out departures
   (``--seed 2``) in one batched env on the GPU, against the same flight on the CPU: the
   recovered sets must agree (both altitude lists are kept in the report).

Writes ``DIR/gpu_check.json`` and prints a summary; exits 1 if a check fails, 2 without CUDA.
The unit-level checks are ``python -m pytest -q -n 0 tests/gpu``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]


def env_rate(n: int, device: str, compile_plant: bool = False, steps: int = 50) -> float:
    from harv_torchrl.envs import HarvSpinEnv

    env = HarvSpinEnv(
        num_envs=n, reset_mode="upset", seed=0, device=device, compile_plant=compile_plant
    )
    td = env.reset()
    g = torch.Generator(device=device).manual_seed(0)

    def step(td):
        a = (torch.rand(n, 3, generator=g, device=device) * 2 - 1) * 0.3
        return env.step(td.set("action", a))["next"]

    for _ in range(5):  # warm-up (and the compile)
        td = step(td)
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    for _ in range(steps):
        td = step(td)
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    return n * steps / (time.perf_counter() - t0)


def fly(policy_dir: Path, device: str, n: int = 200) -> dict:
    from harv_torchrl.controllers import make_controller
    from harv_torchrl.envs import HarvSpinEnv
    from harv_torchrl.evaluation.scenarios import EVAL_TARGET_ALPHA, scenario_states
    from harv_torchrl.evaluation.simulate import simulate

    states, surfaces = scenario_states("departures", n, seed=2)
    out = {}
    for name in ("smc", f"rl={policy_dir}"):
        env = HarvSpinEnv(
            num_envs=n,
            reset_mode="states",
            initial_states=states.to(device),
            initial_surfaces=surfaces.to(device),
            target_alpha=EVAL_TARGET_ALPHA,
            max_seconds=60.0,
            device=device,
        )
        ctrl = make_controller(name)
        if hasattr(ctrl, "to"):
            ctrl = ctrl.to(device)
        t0 = time.perf_counter()
        m = simulate(env, ctrl, stop_when_settled=True, fast=False).metrics()
        out[name.split("=")[0]] = {
            "seconds": time.perf_counter() - t0,
            "recovered": m["recovered"].cpu().tolist(),
            "altitude_lost_ft": m["altitude_lost_ft"].cpu().tolist(),
        }
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="outputs/gpu_check")
    p.add_argument("--frames", type=int, default=500_000)
    args = p.parse_args()
    if not torch.cuda.is_available():
        print("gpu_check: error: CUDA is not available on this machine", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    report: dict = {"device": torch.cuda.get_device_name(0), "torch": torch.__version__}
    rates = {
        "cpu_n4096": env_rate(4096, "cpu", steps=5),
        "cuda_n4096": env_rate(4096, "cuda"),
        "cuda_n16384": env_rate(16384, "cuda"),
        "cuda_n16384_compiled": env_rate(16384, "cuda", compile_plant=True),
    }
    report["env_steps_per_s"] = rates
    print("env control steps/s:", {k: f"{v:,.0f}" for k, v in rates.items()})

    run = out / "train"
    t0 = time.perf_counter()
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "train.py"),
            "device=cuda",
            f"algo.total_frames={args.frames}",
            "progress=false",
            f"hydra.run.dir={run}",
        ],
        capture_output=True,
        text=True,
    )
    report["train"] = {"seconds": time.perf_counter() - t0, "returncode": proc.returncode}
    print(f"train.py device=cuda: exit {proc.returncode}, {report['train']['seconds']:.0f} s")
    if proc.returncode != 0:
        print(proc.stderr[-3000:], file=sys.stderr)
        (out / "gpu_check.json").write_text(json.dumps(report, indent=2))
        return 1
    report["train"]["metrics"] = json.loads((run / "metrics.json").read_text())

    gpu, cpu = fly(run, "cuda"), fly(run, "cpu")
    ok = True
    for name in gpu:
        same = gpu[name]["recovered"] == cpu[name]["recovered"]
        ok &= same
        report[f"fly_{name}"] = {"cuda": gpu[name], "cpu": cpu[name], "same_recovered": same}
        rec = sum(gpu[name]["recovered"])
        print(
            f"{name}: {rec}/200 recovered on cuda ({gpu[name]['seconds']:.1f} s), "
            f"same set as the cpu: {same} ({cpu[name]['seconds']:.1f} s)"
        )
    (out / "gpu_check.json").write_text(json.dumps(report, indent=2))
    print(f"wrote {out / 'gpu_check.json'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
