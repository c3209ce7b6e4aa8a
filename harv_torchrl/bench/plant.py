"""``python -m harv_torchrl.bench plant``: the bare plant.

It measures the batched plant on N aircraft from the seed spin state: derivative
evaluations per second (``N * state_derivative calls/s``) and RK4 steps per second
(``N * plant_step calls/s``, dt = 0.01 s), eager and with ``torch.compile`` (``dynamic=False``,
compiled once per N, compile time reported separately and excluded from the rates).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

from ..dynamics import DEG, default_params, plant_step, state_derivative, wind_to_body
from ..envs.seed import SEED_ALTITUDE_FT, SEED_S0
from .common import calls_per_s, cpu_model, si, sizes_arg

SEED_SPIN = (*SEED_S0, 0.0, SEED_ALTITUDE_FT)  # wind state [V .. gamma, chi, h]


def spin_batch(n: int, dtype: torch.dtype, device: str) -> tuple[torch.Tensor, torch.Tensor]:
    """``n`` body states near the seed spin (relative noise 1e-3) and the spin controls."""
    gen = torch.Generator().manual_seed(0)
    s0 = torch.tensor(SEED_SPIN, dtype=torch.float64)
    xw = s0 + 1e-3 * s0.abs().clamp(min=1.0) * torch.randn(n, 10, generator=gen, dtype=s0.dtype)
    x = wind_to_body(xw).to(dtype=dtype, device=device)
    u = torch.tensor([-25 * DEG, 0.0, 0.0, 1000.0], dtype=dtype, device=device).expand(n, 4)
    return x, u.contiguous()


def bench_plant(args: argparse.Namespace) -> dict:
    """Measure every (N, mode) cell; return header metadata and rows."""
    dtype = getattr(torch, args.dtype)
    params = default_params(dtype=dtype, device=args.device)
    cuda = args.device.startswith("cuda")
    sync = torch.cuda.synchronize if cuda else (lambda: None)

    def deriv(x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return state_derivative(x, u, params)

    def step(x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return plant_step(x, u, params, 0.01)

    compile_sizes = args.sizes if args.compile_sizes == "all" else sizes_arg(args.compile_sizes)
    rows: list[dict] = []
    notes: list[str] = []
    can_compile = not args.no_compile
    for n in args.sizes:
        print(f"[bench plant] N={n}", file=sys.stderr, flush=True)
        x, u = spin_batch(n, dtype, args.device)
        with torch.no_grad():
            d = calls_per_s(deriv, x, u, args.seconds, sync)
            s = calls_per_s(step, x, u, args.seconds, sync)
            rows.append(
                dict(
                    n=n,
                    mode="eager",
                    deriv_per_s=n * d,
                    steps_per_s=n * s,
                    step_ms=1e3 / s,
                    compile_s=None,
                )
            )
            if not can_compile or n not in compile_sizes:
                continue
            torch._dynamo.reset()
            compiled = torch.compile(step, dynamic=False)
            t0 = time.perf_counter()
            try:
                compiled(x, u)
                sync()
            except Exception as exc:  # no C compiler, unsupported backend, ...
                notes.append(
                    f"torch.compile failed ({type(exc).__name__}: "
                    f"{(str(exc).splitlines() or [''])[0][:160]}); eager rows only"
                )
                print(f"note: {notes[-1]}", file=sys.stderr)
                can_compile = False
                continue
            compile_s = time.perf_counter() - t0
            s = calls_per_s(compiled, x, u, args.seconds, sync)
            rows.append(
                dict(
                    n=n,
                    mode="compile",
                    deriv_per_s=None,
                    steps_per_s=n * s,
                    step_ms=1e3 / s,
                    compile_s=compile_s,
                )
            )
    meta = dict(
        torch=torch.__version__,
        threads=torch.get_num_threads(),
        dtype=args.dtype,
        device=torch.cuda.get_device_name() if cuda else "cpu",
        cpu=cpu_model(),
        seconds=args.seconds,
        dt=0.01,
        compile_note="compile rows: plant_step only, dynamic=False, compiled once per N",
        notes=notes,
    )
    return dict(meta=meta, rows=rows)


def render_plant(result: dict, markdown: bool) -> str:
    """The header and table, as plain text or markdown."""
    m = result["meta"]
    head = [
        f"torch {m['torch']} | threads {m['threads']} | dtype {m['dtype']} | "
        f"device {m['device']} | CPU {m['cpu']}",
        f"{m['compile_note']}; RK4 dt={m['dt']} s",
    ]
    head += [f"note: {n}" for n in m["notes"]]
    cols = ["N", "mode", "derivs/s", "RK4 steps/s", "ms/step call", "compile s"]
    body = [
        [
            str(r["n"]),
            r["mode"],
            si(r["deriv_per_s"]),
            si(r["steps_per_s"]),
            f"{r['step_ms']:.3f}",
            "-" if r["compile_s"] is None else f"{r['compile_s']:.1f}",
        ]
        for r in result["rows"]
    ]
    if markdown:
        lines = [f"- {h}" for h in head] + [
            "",
            "| " + " | ".join(cols) + " |",
            "|" + "---:|" * len(cols),
        ]
        return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in body])
    widths = [max(len(c), *(len(r[i]) for r in body)) for i, c in enumerate(cols)]
    fmt = "  ".join(f"{{:>{w}}}" for w in widths)
    return "\n".join(head + ["", fmt.format(*cols)] + [fmt.format(*r) for r in body])


def run_plant(args: argparse.Namespace) -> None:
    import json

    if args.device.startswith("cuda") and not torch.cuda.is_available():
        raise SystemExit("error: --device cuda requested but CUDA is not available")
    torch.set_num_threads(args.threads)
    import torch._inductor.config as inductor_config

    inductor_config.compile_threads = args.threads  # also keep compile workers to --threads
    t0 = time.perf_counter()
    result = bench_plant(args)
    result["meta"]["total_s"] = round(time.perf_counter() - t0, 1)
    print(render_plant(result, args.markdown))
    print(f"\ntotal {result['meta']['total_s']} s")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")


def add_plant_parser(sub) -> None:
    p = sub.add_parser("plant", help="plant derivative / RK4 step throughput")
    p.add_argument("--sizes", type=sizes_arg, default=[1, 64, 1024, 4096, 16384])
    p.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    p.add_argument("--dtype", choices=("float32", "float64"), default="float32")
    p.add_argument("--device", default="cpu", help="cpu | cuda[:i]")
    p.add_argument("--no-compile", action="store_true", help="eager rows only")
    p.add_argument(
        "--compile-sizes",
        default="1024",
        help="comma list of N to also compile, or 'all' (a cold CPU compile of "
        "the RK4 step takes minutes per N)",
    )
    p.add_argument("--seconds", type=float, default=0.5, help="min measuring time per cell")
    p.add_argument("--json", type=Path, help="also write the results here")
    p.add_argument("--markdown", action="store_true", help="print a markdown table")
    p.set_defaults(func=run_plant)
