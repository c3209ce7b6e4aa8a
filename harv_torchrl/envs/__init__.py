"""TorchRL spin-recovery environment, reward transforms and a Gymnasium twin."""

from __future__ import annotations

from .config import EnvConfigError, env_from_config, options_from_config
from .initial_conditions import UpsetDistribution, sample_upsets, spin_bank
from .options import EnvOptions
from .spin_env import HarvSpinEnv
from .terms import TERM_NAMES, Envelope, RecoveryCriteria, Termination

__all__ = [
    "TERM_NAMES",
    "EnvConfigError",
    "EnvOptions",
    "Envelope",
    "HarvSpinEnv",
    "RecoveryCriteria",
    "Termination",
    "UpsetDistribution",
    "env_from_config",
    "options_from_config",
    "sample_upsets",
    "spin_bank",
]
