"""Smoothness regularisers on the policy's mean action (``algo.smoothness``): CAPS (Mysore et
al., "Regularizing Action Policies for Smooth Control with Reinforcement Learning", ICRA 2021).

With a(s) the deterministic action in units of half-travel (``tanh`` of the TanhNormal's
pre-tanh mean, so -1 and 1 are the surface bounds) and s the normalised observation:

- temporal: ``temporal * mean_t ||a(s_t) - a(s_{t+1})||`` over collected transitions (s_{t+1}
  the step's ``("next", "observation")``, the same flight): consecutive commands stay close;
- spatial: ``spatial * mean ||a(s) - a(s + sigma * eps)||``, eps ~ N(0, I) in the normalised
  observation's units: nearby states get nearby commands (a bound on the policy's local gain,
  which is what chatter at the control rate needs).

Both are added to every actor update: PPO's minibatch loss (not during the critic-only warm-up
iterations) and, spatial only, the DAgger warm start's imitation loss (its buffer keeps no
transitions). ``||.||`` is the Euclidean norm (smoothed at zero, so its gradient is finite).
MLP policies only: a recurrent actor's action depends on its hidden state as well.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import torch

from ..checks import plain
from .errors import ConfigError, require
from .networks import loc_scale_module

#: ``algo.smoothness`` when it is not given (both terms off).
SMOOTHNESS_DEFAULTS: dict[str, float] = {"temporal": 0.0, "spatial": 0.0, "sigma": 0.05}
#: Largest weight and noise accepted (past these the regulariser is the whole objective).
MAX_WEIGHT: float = 100.0
MAX_SIGMA: float = 10.0


def validate_smoothness(cfg: Mapping | None) -> dict[str, float]:
    """``algo.smoothness`` as a plain dict with every key present; ``ConfigError`` names a bad
    or unknown key."""
    given = plain(cfg) if cfg is not None else {}
    require(
        isinstance(given, dict),
        f"algo.smoothness must be a mapping of {', '.join(SMOOTHNESS_DEFAULTS)}, got {given!r}",
    )
    unknown = sorted(set(given) - set(SMOOTHNESS_DEFAULTS))
    require(
        not unknown,
        f"algo.smoothness.{unknown[0] if unknown else ''} is not an option; choose from "
        f"{', '.join(SMOOTHNESS_DEFAULTS)}",
    )
    out = dict(SMOOTHNESS_DEFAULTS) | given
    for key, hi in (("temporal", MAX_WEIGHT), ("spatial", MAX_WEIGHT), ("sigma", MAX_SIGMA)):
        v = out[key]
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        require(ok, f"algo.smoothness.{key} must be a finite number, got {v!r}")
        lo_ok = v > 0 if key == "sigma" else v >= 0
        require(
            lo_ok and v <= hi,
            f"algo.smoothness.{key} must be in {'(0' if key == 'sigma' else '[0'}, {hi:g}], "
            f"got {v!r}",
        )
        out[key] = float(v)
    return out


class Smoothness:
    """The regulariser of one actor: ``loss(obs, next_obs)`` returns the weighted sum of the
    active terms and their unweighted values (``losses/smooth_{temporal,spatial}``)."""

    def __init__(self, actor, cfg: Mapping | None, *, recurrent: bool = False) -> None:
        self.cfg = validate_smoothness(cfg)
        self.temporal, self.spatial = self.cfg["temporal"], self.cfg["spatial"]
        self.sigma = self.cfg["sigma"]
        if self.active and recurrent:
            raise ConfigError(
                "algo.smoothness regularises MLP policies only (net.recurrent must be null)"
            )
        self.net = loc_scale_module(actor).module[0] if self.active else None

    @property
    def active(self) -> bool:
        return self.temporal > 0 or self.spatial > 0

    def action(self, obs: torch.Tensor) -> torch.Tensor:
        """The mean action in units of half-travel (differentiable)."""
        return torch.tanh(self.net(obs))

    def loss(
        self,
        obs: torch.Tensor,
        next_obs: torch.Tensor | None = None,
        *,
        generator: torch.Generator | None = None,
    ) -> tuple[torch.Tensor, dict[str, float]]:
        """Weighted regulariser on the normalised observations ``obs`` ``(B, n_obs)`` (and their
        successors ``next_obs`` for the temporal term; without them it is skipped)."""
        a = self.action(obs)
        total = a.new_zeros(())
        stats: dict[str, float] = {}
        if self.temporal > 0 and next_obs is not None:
            d = _distance(a, self.action(next_obs))
            total = total + self.temporal * d
            stats["smooth_temporal"] = float(d.detach())
        if self.spatial > 0:
            eps = torch.randn(obs.shape, generator=generator, device=obs.device, dtype=obs.dtype)
            d = _distance(a, self.action(obs + self.sigma * eps))
            total = total + self.spatial * d
            stats["smooth_spatial"] = float(d.detach())
        return total, stats


def _distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Mean Euclidean distance between rows, ``sqrt(|a - b|^2 + 1e-12)`` (finite gradient at 0)."""
    return ((a - b).square().sum(-1) + 1e-12).sqrt().mean()


__all__ = ["SMOOTHNESS_DEFAULTS", "Smoothness", "validate_smoothness"]
