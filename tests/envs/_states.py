"""Exact initial states for env tests: a degenerate :class:`UpsetDistribution` (low == high)
makes reset mode ``upset`` place every aircraft at one chosen wind-axis state."""

from __future__ import annotations

from harv_torchrl.dynamics import DEG
from harv_torchrl.envs import UpsetDistribution

#: Rows of the handover bank shared by every spin-mode env of the suite.
BANK_SIZE = 8

#: A benign point: 300 ft/s, alpha 10 deg, wings level, level flight at 10,000 ft.
BENIGN = dict(
    V=300.0, alpha=10.0 * DEG, beta=0.0, p=0.0, q=0.0, r=0.0, mu=0.0, gamma=0.0, h=10_000.0
)


def at_state(**overrides: float) -> UpsetDistribution:
    """Upsets that always draw ``BENIGN`` with ``overrides`` (ft/s, rad, rad/s, ft)."""
    unknown = set(overrides) - set(BENIGN)
    if unknown:
        raise ValueError(f"unknown wind-axis entries {sorted(unknown)}; use {sorted(BENIGN)}")
    point = BENIGN | overrides
    return UpsetDistribution(**{k: (float(v), float(v)) for k, v in point.items()})
