"""The environment from a configuration mapping (``cfg.env`` of ``conf/env/*.yaml``)."""

from __future__ import annotations

from collections.abc import Mapping

from .spin_env import HarvSpinEnv


def env_from_config(
    env_cfg: Mapping | None = None, *, device: str = "cpu", seed: int = 0, **overrides
) -> HarvSpinEnv:
    """``HarvSpinEnv(**env_cfg | overrides)``: the keys are its keyword arguments (``name``,
    the config group's label, is dropped). ``env_cfg`` is a plain mapping (a Hydra node goes
    through ``OmegaConf.to_container`` first). Unknown keys raise ``TypeError``, bad values the
    env's own ``ValueError``."""
    kwargs = {k: v for k, v in dict(env_cfg or {}).items() if k != "name"} | overrides
    if kwargs.get("target_alpha_range") is not None:
        kwargs["target_alpha_range"] = tuple(kwargs["target_alpha_range"])
    return HarvSpinEnv(device=device, seed=seed, **kwargs)
