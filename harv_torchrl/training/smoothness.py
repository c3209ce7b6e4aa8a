"""Smoothness regularisers on the policy's mean action (``algo.smoothness``): CAPS (Mysore et
al., "Regularizing Action Policies for Smooth Control with Reinforcement Learning", ICRA 2021).

With a(s) the deterministic action in units of half-travel (``tanh`` of the TanhNormal's
pre-tanh mean, so -1 and 1 are the surface bounds) and s the normalised observation:

- temporal: ``temporal * mean_t ||a(s_t) - a(s_{t+1})||`` over collected transitions (s_{t+1}
  the step's ``("next", "observation")``, the same flight): consecutive commands stay close;
- spatial: ``spatial * mean ||a(s) - a(s + sigma * eps)||``, eps ~ N(0, I) in the normalised
  observation's units: nearby states get nearby commands (a bound on the policy's local gain,
  which is what chatter at the control rate needs).

Both are added to PPO's minibatch loss (not during the critic-only warm-up iterations); with
``warm_start`` the spatial one also to the DAgger warm start's imitation loss (its buffer keeps
no transitions). Measured: at weights 0.2 with ``warm_start`` the warm start's loss ended at
0.167 (the spatial term included) against 0.075 without, and by 3.3M frames PPO had not made up
the worse imitation (docs/experiments.md, "Smoothness"). ``||.||`` is the Euclidean norm
(smoothed at zero, so its gradient is finite).
MLP policies only: a recurrent actor's action depends on its hidden state as well.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch

from ..checks import ConfigError
from ..policies.networks import loc_scale_module
from .schema import validate_smoothness


class Smoothness:
    """The regulariser of one actor: ``loss(obs, next_obs)`` returns the weighted sum of the
    active terms and their unweighted values (``losses/smooth_{temporal,spatial}``)."""

    def __init__(self, actor, cfg: Mapping | None, *, recurrent: bool = False) -> None:
        self.cfg = validate_smoothness(cfg)
        self.temporal, self.spatial = self.cfg["temporal"], self.cfg["spatial"]
        self.sigma = self.cfg["sigma"]
        self.warm_start = self.cfg["warm_start"]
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


__all__ = ["Smoothness"]
