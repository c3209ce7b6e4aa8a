"""TorchRL spin-recovery environment, reward transforms and a Gymnasium twin."""

from __future__ import annotations

from .initial_conditions import UpsetDistribution, sample_upsets, spin_bank
from .spin_env import HarvSpinEnv
from .terms import TERM_NAMES, Envelope, RecoveryCriteria, Termination

__all__ = [
    "TERM_NAMES",
    "Envelope",
    "HarvSpinEnv",
    "RecoveryCriteria",
    "Termination",
    "UpsetDistribution",
    "sample_upsets",
    "spin_bank",
]
