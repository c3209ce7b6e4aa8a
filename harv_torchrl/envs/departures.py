"""Departures: upsets the aircraft really flies into, produced by integrating the plant.

Each candidate starts in wings-level-ish flight (entry airspeed, altitude, angle of attack, bank and
flight-path angle drawn from :class:`DepartureDistribution`), then holds a pro-departure input (aft
stick, random aileron and rudder, a thrust setting) for a random time. The state at the end of the
hold is the handover state a recovery controller starts from. Integration is float64, batched
over all candidates at once (RK4, dt 0.01 s, the env's plant), and the result is cached on disk
keyed by the distribution, the seed and a hash of the plant's source and data, like the spin
bank.

A candidate is kept only when

- it stayed inside the aerodynamic data and the model's envelope during the whole entry (alpha in
  [-14, 90] deg, V in [60, 1,500] ft/s, every state finite),
- it is post-stall at handover (alpha >= ``post_stall_alpha_deg`` or |omega| >=
  ``post_stall_rate``), and
- it hands over at or above ``min_handover_altitude`` (room to recover).

Rejected candidates are replaced by drawing more (the acceptance rate is reported), so a bank of
``size`` rows is always ``size`` valid states; the same distribution and seed give the same bank.

:data:`SPINS` is the same generator with a long, full pro-spin hold (stabilator full aft, rudder
and aileron full with the spin) that keeps only developed spins (|omega| >= 1 rad/s at
handover): the "developed spin" scenario of the benchmark.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass
from functools import lru_cache

import torch

from ..dynamics import DEG, default_params, flight_outputs, plant_step, wind_to_body
from ..dynamics.state import OUT, RATES
from .initial_conditions import cache_dir, plant_fingerprint
from .terms import Envelope

Range = tuple[float, float]


@dataclass(frozen=True)
class DepartureDistribution:
    """Independent uniform ranges (low, high) of a departure; angles in **degrees**, speeds ft/s,
    altitude ft, surfaces deg, thrust lbf, times s.

    Entry (wings-level flight before the departure): ``V``, ``h``, ``alpha_deg`` (entry angle of
    attack), ``mu_deg`` (bank), ``gamma_deg`` (flight-path angle); body rates and sideslip start
    at zero unless ``beta_deg``, ``p``, ``q``, ``r`` (rad/s) give ranges (spin entries). Input held
    for ``hold`` s: ``de_deg`` (negative = aft stick, trailing edge up), ``da_deg``, ``dr_deg``,
    ``thrust``. ``sign_coupled``: the rudder deflects with the entry yaw rate (pro-spin; its
    magnitude from ``dr_deg``), otherwise every input is drawn independently.
    Filters: ``post_stall_alpha_deg``, ``post_stall_rate`` (rad/s; a state is post-stall when
    either is reached), ``min_rate`` (rad/s; a floor on |omega| at handover, 0 = none) and
    ``min_handover_altitude`` (ft).
    """

    V: Range = (200.0, 600.0)
    h: Range = (12_000.0, 30_000.0)
    alpha_deg: Range = (0.0, 12.0)
    beta_deg: Range = (0.0, 0.0)
    p: Range = (0.0, 0.0)
    q: Range = (0.0, 0.0)
    r: Range = (0.0, 0.0)
    mu_deg: Range = (-30.0, 30.0)
    gamma_deg: Range = (-10.0, 30.0)
    de_deg: Range = (-25.0, -15.0)
    da_deg: Range = (-25.0, 25.0)
    dr_deg: Range = (-30.0, 30.0)
    thrust: Range = (1_000.0, 1_000.0)
    hold: Range = (2.0, 10.0)
    sign_coupled: bool = False
    post_stall_alpha_deg: float = 25.0
    post_stall_rate: float = 0.5
    min_rate: float = 0.0
    min_handover_altitude: float = 5_000.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, tuple):
                if len(v) != 2 or not all(math.isfinite(float(x)) for x in v) or v[0] > v[1]:
                    raise ValueError(
                        f"departure range {f.name}={v!r} must be (low, high) with "
                        "finite low <= high"
                    )
        if self.hold[0] <= 0:
            raise ValueError(f"departure hold={self.hold!r} must be > 0 s")
        if self.V[0] < 60.0:
            raise ValueError(f"departure V={self.V!r} must stay >= 60 ft/s (the envelope)")

    @classmethod
    def from_config(cls, cfg) -> DepartureDistribution:
        """From a dict / Hydra node of the fields (lists become tuples); unknown keys are an
        error naming them."""
        if isinstance(cfg, cls):
            return cfg
        d = dict(cfg or {})
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(
                f"departure keys {unknown} are not fields of DepartureDistribution "
                f"({', '.join(sorted(names))})"
            )
        return cls(**{k: tuple(v) if isinstance(v, (list, tuple)) else v for k, v in d.items()})


#: Developed spins: a long full pro-spin hold from a slow entry; only |omega| >= 1 rad/s kept.
SPINS = DepartureDistribution(
    V=(200.0, 350.0),
    h=(25_000.0, 35_000.0),
    alpha_deg=(30.0, 70.0),
    beta_deg=(-5.0, 5.0),
    p=(-0.5, 0.5),
    q=(0.0, 0.3),
    r=(-1.5, 1.5),
    mu_deg=(-30.0, 30.0),
    gamma_deg=(-60.0, 0.0),
    de_deg=(-25.0, -25.0),
    da_deg=(-25.0, 25.0),
    dr_deg=(15.0, 30.0),
    hold=(15.0, 30.0),
    sign_coupled=True,
    min_rate=1.0,
    post_stall_alpha_deg=40.0,
    min_handover_altitude=6_000.0,
)


def _draw(n: int, dist: DepartureDistribution, gen: torch.Generator):
    def u(rng: Range) -> torch.Tensor:
        lo, hi = rng
        return lo + (hi - lo) * torch.rand(n, generator=gen, dtype=torch.float64)

    V, h = u(dist.V), u(dist.h)
    alpha, mu, gamma = u(dist.alpha_deg) * DEG, u(dist.mu_deg) * DEG, u(dist.gamma_deg) * DEG
    beta, p, q, r = u(dist.beta_deg) * DEG, u(dist.p), u(dist.q), u(dist.r)
    de, da, dr = u(dist.de_deg) * DEG, u(dist.da_deg) * DEG, u(dist.dr_deg) * DEG
    if dist.sign_coupled:  # rudder with the yaw rate (pro-spin); from r = 0 its own sign
        sign = torch.where(r != 0, torch.sign(r), torch.sign(dr))
        dr = dr.abs() * sign
    thrust, hold = u(dist.thrust), u(dist.hold)
    zero = torch.zeros(n, dtype=torch.float64)
    xw = torch.stack((V, alpha, beta, p, q, r, mu, gamma, zero, h), -1)
    controls = torch.stack((de, da, dr, thrust), -1)
    return wind_to_body(xw), controls, hold


def _integrate(n: int, dist: DepartureDistribution, gen: torch.Generator, dt: float):
    """Candidates' handover states ``(n, 13)``, held controls ``(n, 4)`` and a keep mask."""
    x, controls, hold = _draw(n, dist, gen)
    env = Envelope()
    params = default_params(dtype=torch.float64)
    steps = torch.round(hold / dt).long()
    inside = torch.ones(n, dtype=torch.bool)
    out = x.clone()
    for k in range(1, int(steps.max()) + 1):
        x = plant_step(x, controls, params, dt)
        y = flight_outputs(x)
        flying = k <= steps
        V, alpha, h = y[:, OUT["V"]], y[:, OUT["alpha"]], y[:, OUT["h"]]
        ok = (
            torch.isfinite(x).all(-1)
            & (alpha >= env.alpha_min)
            & (alpha <= env.alpha_max)
            & (V >= env.v_min)
            & (V <= env.v_max)
            & (h > env.h_min)
        )
        inside &= ok | ~flying
        x = torch.where(inside[:, None], x, out)  # a row that left the data stops changing
        out = torch.where((k == steps)[:, None], x, out)
    y = flight_outputs(out)
    omega = out[:, RATES].norm(dim=-1)
    post_stall = (y[:, OUT["alpha"]] >= dist.post_stall_alpha_deg * DEG) | (
        omega >= dist.post_stall_rate
    )
    keep = (
        inside
        & post_stall
        & (omega >= dist.min_rate)
        & (y[:, OUT["h"]] >= dist.min_handover_altitude)
    )
    return out, controls, keep


#: Format tag of a cached departure bank (:mod:`.cache`).
DEPARTURE_BANK_FORMAT = "harv_torchrl/departure-bank-v1"


def _bank_problem(record: dict, size: int) -> str | None:
    """What is wrong with a cached departure bank of ``size`` rows, or None."""
    from .cache import tensor_problem

    problem = tensor_problem(record.get("states"), "states", (size, 13)) or tensor_problem(
        record.get("controls"), "controls", (size, 4)
    )
    if problem is not None:
        return problem
    acc = record.get("acceptance")
    if isinstance(acc, bool) or not isinstance(acc, (int, float)) or not 0 < acc <= 1:
        return f"acceptance is {acc!r}, not a fraction in (0, 1]"
    return None


@lru_cache(maxsize=8)
def _bank_cpu(
    size: int, dist: DepartureDistribution, seed: int, dt: float
) -> tuple[torch.Tensor, torch.Tensor, float]:
    from .cache import load_record, store_record

    key = hashlib.sha256(repr((size, dist, seed, dt)).encode()).hexdigest()[:16]
    cache = cache_dir()
    fingerprint = plant_fingerprint()
    path = cache / f"departure_bank_{fingerprint}_{key}.pt" if cache else None
    record = load_record(
        path,
        fmt=DEPARTURE_BANK_FORMAT,
        fingerprint=fingerprint,
        key=key,
        check=lambda r: _bank_problem(r, size),
        what="departure bank",
        legacy=lambda obj: obj if isinstance(obj, dict) and "states" in obj else None,
    )
    if record is not None:
        return record["states"], record["controls"], float(record["acceptance"])
    gen = torch.Generator().manual_seed(seed)
    states, controls, tried, kept = [], [], 0, 0
    batch = max(64, size)
    while kept < size:
        if tried > 50 * size + 1000:
            raise ValueError(
                f"departure distribution {dist} accepted {kept} of {tried} "
                "candidates; widen its ranges or relax its filters"
            )
        x, u, keep = _integrate(batch, dist, gen, dt)
        states.append(x[keep])
        controls.append(u[keep])
        tried, kept = tried + batch, kept + int(keep.sum())
        batch = max(64, min(4 * size, round(1.2 * (size - kept) * tried / max(kept, 1))))
    states = torch.cat(states)[:size]
    controls = torch.cat(controls)[:size]
    acceptance = kept / tried
    store_record(
        path,
        {
            "format": DEPARTURE_BANK_FORMAT,
            "fingerprint": fingerprint,
            "key": key,
            "states": states,
            "controls": controls,
            "acceptance": acceptance,
        },
    )
    return states, controls, acceptance


def departure_bank(
    size: int = 2048,
    dist: DepartureDistribution = DepartureDistribution(),
    *,
    seed: int = 0,
    dt: float = 0.01,
    dtype: torch.dtype = torch.float32,
    device=None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``size`` departure handover states ``(size, 13)`` (body axes) and the controls held into
    them ``(size, 4)`` [de, da, dr, T], integrated in float64 and cached per arguments."""
    if size < 1:
        raise ValueError(f"departure bank size must be >= 1, got {size}")
    states, controls, _ = _bank_cpu(
        int(size), DepartureDistribution.from_config(dist), int(seed), float(dt)
    )
    return (states.to(dtype=dtype, device=device), controls.to(dtype=dtype, device=device))
