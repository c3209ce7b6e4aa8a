"""Shared pieces of the benchmarks: machine description, timing loops, peak memory, formatting,
and the fresh-process runner every measured cell goes through."""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch


def cpu_model() -> str:
    """CPU model name from ``/proc/cpuinfo``, else :func:`platform.processor`."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine(threads: int, device: str = "cpu") -> dict:
    """What the numbers were measured on."""
    cuda = device.startswith("cuda")
    try:
        load = os.getloadavg()[0]
    except OSError:  # pragma: no cover
        load = float("nan")
    return dict(
        cpu=cpu_model(),
        cores=os.cpu_count(),
        threads=threads,
        device=torch.cuda.get_device_name() if cuda else "cpu",
        torch=torch.__version__,
        python=platform.python_version(),
        load_1min=round(load, 2),
    )


def sizes_arg(text: str) -> list[int]:
    """``"1,64,1024"`` -> ``[1, 64, 1024]`` (argparse type); integers >= 1 only."""
    import argparse

    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma list of integers") from None
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: sizes must be integers >= 1")
    return values


def batch_parser(description: str, controllers: str) -> argparse.ArgumentParser:
    """The arguments of a bench that flies controllers on a held-out batch (as ``harv
    evaluate`` names it): ``--controllers`` (default ``controllers``), ``--scenario``, ``-n``,
    ``--seed``, ``--seconds`` and ``--threads``; checked by :func:`check_batch`."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument(
        "--controllers",
        default=controllers,
        help=f"comma list, as harv evaluate's (smc, pare, rl=RUN_DIR, ...; default {controllers})",
    )
    p.add_argument(
        "--scenario",
        default="departures",
        choices=("seed", "departures", "spins"),
        help="the held-out batch (default departures)",
    )
    p.add_argument("-n", type=int, default=100, help="aircraft of the batch (default 100)")
    p.add_argument("--seed", type=int, default=2, help="the batch's draw (default 2)")
    p.add_argument(
        "--seconds", type=float, default=40.0, help="flight after handover, s (default 40)"
    )
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    return p


def check_batch(p: argparse.ArgumentParser, a: argparse.Namespace) -> None:
    """``p.error`` (exit 2, the values named) unless :func:`batch_parser`'s ``-n`` and
    ``--threads`` are at least 1 and ``--seconds`` is finite and positive."""
    if a.n < 1 or not (a.seconds > 0 and math.isfinite(a.seconds)) or a.threads < 1:
        p.error(
            f"-n and --threads must be >= 1 and --seconds finite and > 0, got {a.n}, "
            f"{a.threads} and {a.seconds}"
        )


def rate(
    fn: Callable[[], object],
    seconds: float,
    sync: Callable[[], None] = lambda: None,
    warmup: int = 3,
) -> float:
    """Calls per second of ``fn()``: ``warmup`` calls, then doubling chunks until ``seconds``."""
    for _ in range(warmup):
        fn()
    sync()
    calls, chunk, elapsed = 0, 1, 0.0
    while elapsed < seconds:
        t0 = time.perf_counter()
        for _ in range(chunk):
            fn()
        sync()
        elapsed += time.perf_counter() - t0
        calls += chunk
        chunk *= 2
    return calls / elapsed


def calls_per_s(
    fn: Callable[[torch.Tensor, torch.Tensor], object],
    x: torch.Tensor,
    u: torch.Tensor,
    seconds: float,
    sync: Callable[[], None],
) -> float:
    """Calls per second of ``fn(x, u)`` (see :func:`rate`)."""
    return rate(lambda: fn(x, u), seconds, sync)


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far, MiB (Linux reports KiB, macOS bytes)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024 * 1024) if sys.platform == "darwin" else peak / 1024


def peak_cuda_mb(device: str) -> float | None:
    if device.startswith("cuda"):
        return torch.cuda.max_memory_allocated() / 2**20
    return None


def si(v: float | None) -> str:
    """3 significant-ish figures with a k/M/G suffix; ``-`` for missing."""
    if v is None:
        return "-"
    for scale, suffix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(v) >= scale:
            return f"{v / scale:.2f}{suffix}"
    return f"{v:.0f}" if abs(v) >= 100 else f"{v:.1f}"


class CellTimeout(Exception):
    """A cell ran past its wall-clock budget; ``partial`` holds its last progress report."""

    def __init__(self, partial: dict | None) -> None:
        super().__init__("cell timed out")
        self.partial = partial


def run_cell(kind: str, spec: dict, *, timeout: float | None = None) -> dict:
    """Run one measurement in a fresh Python process (so peak memory and compile caches belong
    to that cell alone) and return its JSON result.

    The child prints JSON lines; each ``{"progress": ...}`` line replaces the partial result
    that a timeout reports, the last plain line is the result."""
    cmd = [sys.executable, "-m", "harv_torchrl.bench", "_cell", kind, json.dumps(spec)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    partial, result = None, None
    deadline = None if timeout is None else time.monotonic() + timeout
    import selectors

    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    try:
        while True:
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                proc.kill()
                proc.wait()
                raise CellTimeout(partial)
            if not sel.select(timeout=left):
                continue
            line = proc.stdout.readline()
            if not line:
                break
            try:
                obj = json.loads(line)
            except json.JSONDecodeError:
                print(line, end="", file=sys.stderr)
                continue
            if isinstance(obj, dict) and "progress" in obj:
                partial = obj["progress"]
            else:
                result = obj
    finally:
        sel.close()
    if proc.wait() != 0 or result is None:
        raise RuntimeError(f"benchmark cell {kind} {spec} failed (exit {proc.returncode})")
    return result


def emit(obj: dict, progress: bool = False) -> None:
    """Child side of :func:`run_cell`."""
    print(json.dumps({"progress": obj} if progress else obj), flush=True)
