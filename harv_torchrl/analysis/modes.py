"""Eigen-analysis of an 8-state linear model: one entry per real eigenvalue or complex pair."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from ..dynamics.state import PAPER_STATE

_LONG = {"V", "alpha", "q", "gamma"}


@dataclass(frozen=True)
class Mode:
    """A real eigenvalue or a complex pair (represented by the one with positive imaginary part)."""

    eigenvalue: complex
    natural_frequency: float  # rad/s, |lambda|
    damping_ratio: float  # -Re/|lambda|; negative means unstable
    period_s: float | None  # 2*pi/Im for oscillatory modes
    time_to_half_or_double_s: float | None  # ln 2 / |Re|
    dominant_states: tuple[str, ...]
    name: str

    @property
    def stable(self) -> bool:
        return self.eigenvalue.real < 0

    def to_json(self) -> dict:
        return {
            "eigenvalue": [self.eigenvalue.real, self.eigenvalue.imag],
            "natural_frequency_rad_s": self.natural_frequency,
            "damping_ratio": self.damping_ratio,
            "period_s": self.period_s,
            "time_to_half_or_double_s": self.time_to_half_or_double_s,
            "dominant_states": list(self.dominant_states),
            "stable": self.stable,
            "name": self.name,
        }


def _name(lam: complex, dominant: tuple[str, ...]) -> str:
    """Classic mode name where the participation pattern is unambiguous, else a description."""
    oscillatory = abs(lam.imag) > 1e-9
    top = dominant[0]
    long = set(dominant[:2]) <= _LONG
    if oscillatory:
        if long and "V" in dominant[:2]:
            return "phugoid"
        if long:
            return "short period"
        if top in ("beta", "r") or set(dominant[:2]) <= {"beta", "r", "p", "mu"}:
            return "dutch roll"
        return "coupled oscillation"
    if top == "p":
        return "roll subsidence"
    if top == "mu":
        return "spiral"
    return (
        "longitudinal"
        if long
        else "lateral-directional"
        if not set(dominant[:2]) & _LONG
        else "coupled"
    ) + " aperiodic"


def mode_summary(A: torch.Tensor, x8: torch.Tensor) -> list[Mode]:
    """Modes of ``A`` (8x8); eigenvector entries are scaled (V by the trim speed, angles and
    rates by 1 rad, 1 rad/s) before ranking the two dominant states."""
    scale = torch.ones(8, dtype=A.dtype)
    scale[0] = max(float(x8[0]), 1.0)
    vals, vecs = torch.linalg.eig(A)
    modes = []
    for k in range(vals.shape[0]):
        lam = complex(vals[k])
        if lam.imag < -1e-9:
            continue
        mag = (vecs[:, k].abs() / scale).tolist()
        order = sorted(range(8), key=lambda i: -mag[i])
        dominant = tuple(PAPER_STATE[i] for i in order[:3])
        wn = abs(lam)
        modes.append(
            Mode(
                eigenvalue=lam,
                natural_frequency=wn,
                damping_ratio=(-lam.real / wn) if wn > 0 else 0.0,
                period_s=(2 * math.pi / lam.imag) if lam.imag > 1e-9 else None,
                time_to_half_or_double_s=(math.log(2) / abs(lam.real)) if lam.real != 0 else None,
                dominant_states=dominant,
                name=_name(lam, dominant),
            )
        )
    return sorted(modes, key=lambda m: m.eigenvalue.real)
