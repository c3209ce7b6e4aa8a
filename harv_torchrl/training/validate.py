"""Validation of the whole composed ``train.py`` config, before any work.

Every check raises :class:`ConfigError` with one line naming the key, the bad value and what is
allowed; ``train.py`` prints it as ``train.py: error: ...`` and exits 2. What is checked:

- types: integers where counts are meant (``seed``, ``threads``, ``env.num_envs``,
  ``algo.total_frames``, ``algo.epochs``, ...), numbers where quantities are, booleans for
  switches (a string such as ``algo.lr=abc`` is named, not compared);
- ranges and documented maxima: :data:`LIMITS` (e.g. ``algo.total_frames`` in [1, 1e10],
  ``eval.every`` and ``checkpoint.every`` >= 1, ``eval.seconds`` in (0, 600]);
- cross-field rules: ``env.control_period`` a positive multiple of ``env.dt``,
  ``algo.frames_per_batch`` a multiple of ``env.num_envs``, ``algo.minibatch_size`` at most
  ``algo.frames_per_batch``;
- the env itself: ``HarvSpinEnv``'s own ``ValueError`` (bad reset mode, distribution, mixture,
  ...) becomes a ``ConfigError`` when the trainer builds it (:func:`.builders.make_base_env`);
- a resumed checkpoint must match ``net`` (checked by the trainer when it loads the weights).
"""

from __future__ import annotations

import math
import numbers

from omegaconf import DictConfig, OmegaConf

from .errors import ConfigError

#: (key, kind, low, high, low_open): kind "int" | "num" | "bool"; None = unbounded.
LIMITS: tuple[tuple[str, str, float | None, float | None, bool], ...] = (
    ("seed", "int", 0, 2**63 - 1, False),
    ("threads", "int", 1, 256, False),
    ("progress", "bool", None, None, False),
    ("eval.every", "int", 1, None, False),
    ("eval.seconds", "num", 0, 600, True),
    ("checkpoint.every", "int", 1, None, False),
    ("env.num_envs", "int", 1, 1_000_000, False),
    ("env.control_period", "num", 0, 10, True),
    ("env.max_seconds", "num", 0, 3_600, True),
    ("env.failure_penalty", "num", 0, None, False),
    ("env.handover_noise", "num", 0, None, False),
    ("env.bank_size", "int", 1, 1_000_000, False),
    ("env.hold_seconds", "num", 0, 300, False),
    ("env.thrust", "num", 0, 50_000, False),
    ("env.obs_noise", "num", 0, 100, False),
    ("env.action_delay", "int", 0, 1, False),
    ("env.throttle", "bool", None, None, False),
    ("env.max_thrust", "num", 0, 100_000, True),
    ("env.departure_bank_size", "int", 1, 1_000_000, False),
    ("algo.lr", "num", 0, 1, True),
    ("algo.gamma", "num", 0, 1, True),
    ("algo.gae_lambda", "num", 0, 1, False),
    ("algo.clip_epsilon", "num", 0, None, True),
    ("algo.epochs", "int", 1, 1_000, False),
    ("algo.minibatch_size", "int", 1, None, False),
    ("algo.entropy_coeff", "num", 0, None, False),
    ("algo.critic_coeff", "num", 0, None, False),
    ("algo.max_grad_norm", "num", 0, None, True),
    ("algo.frames_per_batch", "int", 1, 100_000_000, False),
    ("algo.total_frames", "int", 1, 10_000_000_000, False),
    ("algo.critic_warmup_iters", "int", 0, None, False),
)


def _get(cfg: DictConfig, key: str):
    node = cfg
    for part in key.split("."):
        if node is None or part not in node:
            return _MISSING
        node = node[part]
    return node


_MISSING = object()


def _check(key: str, value, kind: str, lo, hi, lo_open: bool) -> None:
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{key} must be true or false, got {value!r}")
        return
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        what = "an integer" if kind == "int" else "a number"
        raise ConfigError(f"{key} must be {what}, got {value!r}")
    if kind == "int" and not float(value).is_integer():
        raise ConfigError(f"{key} must be an integer, got {value!r}")
    if not math.isfinite(float(value)):
        raise ConfigError(f"{key} must be finite, got {value!r}")
    low_bad = lo is not None and (value <= lo if lo_open else value < lo)
    high_bad = hi is not None and value > hi
    if low_bad or high_bad:
        lo_s = "(" if lo_open else "["
        lo_txt = "-inf" if lo is None else f"{lo:g}"
        hi_txt = "inf" if hi is None else f"{hi:g}"
        raise ConfigError(f"{key} must be in {lo_s}{lo_txt}, {hi_txt}], got {value!r}")


def validate_config(cfg: DictConfig) -> None:
    """Raise :class:`ConfigError` for the first bad value of ``cfg`` (module docstring)."""
    try:
        OmegaConf.resolve(cfg)
    except Exception as err:  # an interpolation that does not resolve
        raise ConfigError(f"config does not resolve: {err}") from None
    for key, kind, lo, hi, lo_open in LIMITS:
        value = _get(cfg, key)
        if value is _MISSING or (value is None and key.startswith("env.")):
            continue
        _check(key, value, kind, lo, hi, lo_open)
    env, algo = cfg.env, cfg.algo
    dt = float(env.get("dt", 0.01))
    period = float(env.control_period)
    if dt <= 0 or abs(period / dt - round(period / dt)) > 1e-6:
        raise ConfigError(f"env.control_period={period} must be a positive multiple of env.dt={dt}")
    fpb, n = int(algo.frames_per_batch), int(env.num_envs)
    if fpb % n:
        raise ConfigError(f"algo.frames_per_batch={fpb} must be a multiple of env.num_envs={n}")
    if int(algo.minibatch_size) > fpb:
        raise ConfigError(
            f"algo.minibatch_size {algo.minibatch_size} exceeds frames_per_batch {fpb}"
        )
