"""Trim, equilibria and linearization of the HARV by autograd (float64)."""

from __future__ import annotations

from .modes import Mode, mode_summary
from .solve import TrimError, levenberg_marquardt
from .trim import SEED_S0, TrimResult, linearize, spin_equilibrium, trim_level

__all__ = [
    "SEED_S0",
    "Mode",
    "TrimError",
    "TrimResult",
    "levenberg_marquardt",
    "linearize",
    "mode_summary",
    "spin_equilibrium",
    "trim_level",
]
