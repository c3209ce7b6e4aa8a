"""Validation of the whole composed ``train.py`` config, before any work.

Every check raises :class:`ConfigError` with one line naming the key, the bad value and what is
allowed; ``train.py`` prints it as ``train.py: error: ...`` and exits 2. What is checked:

- ``cfg.env``: a structured config, built as :class:`~harv_torchrl.envs.EnvOptions`
  (:func:`~harv_torchrl.envs.options_from_config`), which checks its own types, ranges
  (:data:`~harv_torchrl.envs.options.LIMITS`), choices and cross-field rules once;
- ``cfg.algo``: :func:`~.builders.validate_algo`, the one place of its rules (types and ranges
  of :data:`~.builders.ALGO_LIMITS`, e.g. ``algo.total_frames`` in [1, 1e10]; the minibatch
  within the batch; the choices); the builders that take ``cfg.algo`` run the same function;
- the top level, ``eval`` and ``checkpoint``: types (integers where counts are meant, numbers
  where quantities are, booleans for switches; a string such as ``algo.lr=abc`` is named, not
  compared) and ranges (:data:`LIMITS`, e.g. ``eval.every`` >= 1);
- the cross-group rule: ``algo.frames_per_batch`` a multiple of ``env.num_envs``;
- a resumed checkpoint must match ``net`` (checked by the trainer when it loads the weights).
"""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from ..checks import Limit, check_value
from ..envs.config import EnvConfigError, options_from_config
from .builders import validate_algo
from .errors import ConfigError

#: The top-level, ``eval`` and ``checkpoint`` checks (:data:`~harv_torchrl.checks.Limit`).
LIMITS: tuple[Limit, ...] = (
    ("seed", "int", 0, 2**63 - 1, False),
    ("threads", "int", 1, 256, False),
    ("progress", "bool", None, None, False),
    ("eval.every", "int", 1, None, False),
    ("eval.seconds", "num", 0, 600, True),
    ("checkpoint.every", "int", 1, None, False),
)


def _get(cfg: DictConfig, key: str):
    node = cfg
    for part in key.split("."):
        if node is None or part not in node:
            return _MISSING
        node = node[part]
    return node


_MISSING = object()


def validate_config(cfg: DictConfig) -> None:
    """Raise :class:`ConfigError` for the first bad value of ``cfg`` (module docstring)."""
    try:
        OmegaConf.resolve(cfg)
    except Exception as err:  # an interpolation that does not resolve
        raise ConfigError(f"config does not resolve: {err}") from None
    for key, kind, lo, hi, lo_open in LIMITS:
        value = _get(cfg, key)
        if value is not _MISSING:
            check_value(key, value, kind, lo, hi, lo_open, error=ConfigError)
    validate_algo(cfg.algo)  # the algo's rules, in one place (builders.ALGO_LIMITS)
    try:  # the env's structured config validates its own fields (EnvOptions)
        env = options_from_config(cfg.env)
    except EnvConfigError as err:
        raise ConfigError(str(err)) from None
    algo = cfg.algo
    fpb, n = int(algo.frames_per_batch), env.num_envs
    if fpb % n:
        raise ConfigError(f"algo.frames_per_batch={fpb} must be a multiple of env.num_envs={n}")
