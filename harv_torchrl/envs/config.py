"""The environment from a configuration node (``cfg.env`` of ``conf/env/*.yaml``).

``cfg.env`` is a structured config: its ``_target_`` is :class:`~.options.EnvOptions` (or a
subclass of it), the other keys are that dataclass's fields, and ``hydra.utils.instantiate``
builds it; the dataclass validates every value once, on construction. Errors are one line,
prefixed with ``env.`` where they name a field (``env.num_envs must be in [1, 1e+06], got 0``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from ..checks import plain
from .options import EnvOptions
from .spin_env import HarvSpinEnv

DEFAULT_TARGET = "harv_torchrl.envs.EnvOptions"


class EnvConfigError(ValueError):
    """A bad ``cfg.env``: one line naming the key and what is allowed."""


def options_from_config(env_cfg: Mapping | None = None, **overrides) -> EnvOptions:
    """``hydra.utils.instantiate(env_cfg | overrides)`` as an :class:`EnvOptions` (the
    ``_target_`` defaults to it, for plain dicts). A key that is not a field of the target, or
    a value the dataclass rejects, raises :class:`EnvConfigError`."""
    from hydra.utils import get_class, instantiate

    cfg = plain(env_cfg) | overrides
    target = cfg.pop("_target_", None) or DEFAULT_TARGET
    try:
        cls = get_class(target)
    except Exception:
        raise EnvConfigError(f"env._target_ {target!r} is not an importable class") from None
    if not (isinstance(cls, type) and issubclass(cls, EnvOptions)):
        raise EnvConfigError(f"env._target_ {target!r} is not EnvOptions or a subclass of it")
    fields = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(cfg) - fields)
    if unknown:
        raise EnvConfigError(
            f"env.{unknown[0]} is not an env option; choose from {', '.join(sorted(fields))}"
        )
    try:
        return instantiate({"_target_": target, **cfg}, _convert_="all")
    except Exception as err:  # the dataclass's own one-line check, under Hydra's wrapper
        cause = err.__cause__ or err
        msg = str(cause)
        head = msg.split(" ", 1)[0].split("=", 1)[0].split(".", 1)[0].split("[", 1)[0]
        raise EnvConfigError(f"env.{msg}" if head in fields else f"env config: {msg}") from None


def env_from_config(
    env_cfg: Mapping | None = None,
    *,
    device: str = "cpu",
    seed: int = 0,
    initial_states=None,
    initial_surfaces=None,
    dtype=None,
    **overrides,
) -> HarvSpinEnv:
    """``HarvSpinEnv(options_from_config(env_cfg, **overrides))``; ``device``, ``seed``,
    ``dtype`` and the given states of ``reset_mode="states"`` go to the env itself."""
    extra = {"dtype": dtype} if dtype is not None else {}
    return HarvSpinEnv(
        options_from_config(env_cfg, **overrides),
        device=device,
        seed=seed,
        initial_states=initial_states,
        initial_surfaces=initial_surfaces,
        **extra,
    )
