"""Initial-condition samplers for the spin-recovery task.

- :func:`spin_bank` -- handover states of the paper's scenario: s0 at 15,000 ft held pro-spin
  (stabilator -25 deg) for 30 s, integrated once for a whole batch and cached, so resets draw rows
  instead of re-simulating the hold. Row 0 is the noise-free seed handover; the other rows start
  from s0 perturbed by Gaussian noise of the given standard deviations.
- :func:`sample_upsets` -- random post-stall and spin states from :class:`UpsetDistribution`.

Every draw uses an explicit ``torch.Generator``: same seed, same states.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import torch

from ..dynamics import (
    DEG,
    IDLE_THRUST_LBF,
    default_params,
    integrate,
    saturate,
    surface_bounds,
    wind_to_body,
)
from .seed import HOLD_SECONDS, PRO_SPIN_SURFACES, SEED_ALTITUDE_FT, SEED_S0

#: Default noise on s0 for bank rows 1..: V, alpha, beta, p, q, r, mu, gamma (ft/s, rad, rad/s).
S0_NOISE_STD: tuple[float, ...] = (10.0, 0.05, 0.02, 0.1, 0.05, 0.1, 0.1, 0.02)


def cache_dir() -> Path | None:
    """Where computed banks are kept: ``$HARV_CACHE_DIR`` or ``~/.cache/harv_torchrl``;
    ``HARV_CACHE_DIR=off`` disables the disk cache."""
    where = os.environ.get("HARV_CACHE_DIR", str(Path.home() / ".cache" / "harv_torchrl"))
    return None if where == "off" else Path(where)


def plant_fingerprint() -> str:
    """Hash of the plant's source and data: a cached bank is reused only for identical physics.
    ``dynamics/single.py`` (the Gymnasium twin's scalar copy of the equations) is left out: no
    bank or bound is computed with it, so editing it invalidates none of them."""
    pkg = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    sources = [f for f in (pkg / "dynamics").glob("*.py") if f.name != "single.py"]
    for f in sorted([*sources, pkg / "data" / "harv_aero.json"]):
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


#: Format tag of a cached spin bank (:mod:`.cache`).
SPIN_BANK_FORMAT = "harv_torchrl/spin-bank-v1"


@lru_cache(maxsize=8)
def _spin_bank_cpu(
    size: int, hold: float, dt: float, noise: tuple[float, ...], seed: int, altitude: float
) -> torch.Tensor:
    from .cache import load_record, store_record, tensor_problem

    key = hashlib.sha256(repr((size, hold, dt, noise, seed, altitude)).encode()).hexdigest()[:16]
    cache = cache_dir()
    fingerprint = plant_fingerprint()
    path = cache / f"spin_bank_{fingerprint}_{key}.pt" if cache else None
    record = load_record(
        path,
        fmt=SPIN_BANK_FORMAT,
        fingerprint=fingerprint,
        key=key,
        check=lambda r: tensor_problem(r.get("states"), "states", (size, 13)),
        what="spin bank",
        legacy=lambda obj: {"states": obj} if isinstance(obj, torch.Tensor) else None,
    )
    if record is not None:
        return record["states"]
    bank = _integrate_hold(size, hold, dt, noise, seed, altitude)
    # rows whose hold diverged numerically become row 0 (so a cached bank is all finite)
    bank = torch.where(torch.isfinite(bank).all(-1, keepdim=True), bank, bank[:1])
    store_record(
        path, {"format": SPIN_BANK_FORMAT, "fingerprint": fingerprint, "key": key, "states": bank}
    )
    return bank


def _integrate_hold(
    size: int, hold: float, dt: float, noise: tuple[float, ...], seed: int, altitude: float
) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    s0 = torch.tensor(SEED_S0, dtype=torch.float64).expand(size, 8).clone()
    eps = torch.randn(size, 8, generator=gen, dtype=torch.float64)
    eps[0] = 0.0
    s0 = s0 + eps * torch.tensor(noise, dtype=torch.float64)
    tail = torch.tensor((0.0, altitude), dtype=torch.float64).expand(size, 2)
    x = wind_to_body(torch.cat((s0, tail), -1))
    params = default_params(dtype=torch.float64)
    lo, hi = surface_bounds()
    u = torch.cat(
        (
            saturate(torch.tensor(PRO_SPIN_SURFACES, dtype=torch.float64), lo, hi),
            torch.tensor((IDLE_THRUST_LBF,), dtype=torch.float64),
        )
    ).expand(size, 4)
    return integrate(x, u, params, dt, round(hold / dt))


def spin_bank(
    size: int = 64,
    *,
    hold: float = HOLD_SECONDS,
    dt: float = 0.01,
    noise: tuple[float, ...] = S0_NOISE_STD,
    seed: int = 0,
    altitude: float = SEED_ALTITUDE_FT,
    dtype: torch.dtype = torch.float32,
    device=None,
) -> torch.Tensor:
    """Body states ``(size, 13)`` at handover after the pro-spin hold (float64 integration,
    cached per arguments). Rows whose hold diverged numerically are replaced by row 0."""
    if size < 1:
        raise ValueError(f"spin bank size must be >= 1, got {size}")
    bank = _spin_bank_cpu(
        int(size),
        float(hold),
        float(dt),
        tuple(float(v) for v in noise),
        int(seed),
        float(altitude),
    )
    ok = torch.isfinite(bank).all(-1, keepdim=True)
    bank = torch.where(ok, bank, bank[:1])
    return bank.to(dtype=dtype, device=device)


@dataclass(frozen=True)
class UpsetDistribution:
    """Independent uniform ranges (low, high) of an upset initial condition.

    Training default: post-stall and spin states, alpha 30-90 deg with large rates, random
    sideslip, bank and flight path. Units: ft/s, rad, rad/s, ft.
    """

    V: tuple[float, float] = (150.0, 450.0)
    alpha: tuple[float, float] = (30.0 * DEG, 88.0 * DEG)
    beta: tuple[float, float] = (-20.0 * DEG, 20.0 * DEG)
    p: tuple[float, float] = (-1.5, 1.5)
    q: tuple[float, float] = (-0.5, 0.5)
    r: tuple[float, float] = (-2.0, 2.0)
    mu: tuple[float, float] = (-180.0 * DEG, 180.0 * DEG)
    gamma: tuple[float, float] = (-90.0 * DEG, 0.0)
    h: tuple[float, float] = (9_000.0, 20_000.0)

    def bounds(self) -> torch.Tensor:
        """``(9, 2)`` low/high for [V, alpha, beta, p, q, r, mu, gamma, h]."""
        return torch.tensor(
            (self.V, self.alpha, self.beta, self.p, self.q, self.r, self.mu, self.gamma, self.h),
            dtype=torch.float64,
        )


def sample_upsets(
    n: int,
    generator: torch.Generator,
    dist: UpsetDistribution = UpsetDistribution(),
    *,
    dtype: torch.dtype = torch.float32,
    device=None,
) -> torch.Tensor:
    """``n`` body states ``(n, 13)`` drawn uniformly from ``dist`` (heading 0, at the origin)."""
    b = dist.bounds().to(device=generator.device)
    u = torch.rand(n, 9, generator=generator, dtype=torch.float64, device=generator.device)
    v = b[:, 0] + u * (b[:, 1] - b[:, 0])
    xw = torch.cat((v[:, :8], torch.zeros_like(v[:, :1]), v[:, 8:]), -1)
    return wind_to_body(xw).to(dtype=dtype, device=device)
