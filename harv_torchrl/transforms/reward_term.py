"""The base of every reward transform: :class:`RewardTerm` adds its part to ``"reward"``.

Parts compose in any order (the env contributes the failure penalty to ``"reward"``) and each is
recorded under ``("reward_parts", part_name)`` for logging. The paper's terms are in
:mod:`.rewards`; a project's own is a subclass named by its ``_target_`` in ``conf/reward``.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import Transform


def _term(name: str) -> tuple[str, str]:
    return ("reward_terms", name)


class RewardTerm(Transform):
    """A reward term: adds ``self.part(tensordict, next_tensordict)`` (``(N, 1)``) to
    ``"reward"`` and records it under ``("reward_parts", part_name)``.

    Subclass it, call ``super().__init__(in_keys)`` with the entries ``part`` reads (e.g.
    ``("reward_terms", "rate_norm")``, the env's :data:`~harv_torchrl.envs.terms.TERM_NAMES`)
    and set ``part_name``; one entry with its ``_target_`` in ``conf/reward/*.yaml`` (or
    ``+reward.<name>=...`` on the command line) puts it in training (docs/plant.md, "Reward terms").
    ``tensordict`` is the transition's state before the step (``None`` offline)."""

    part_name: str = "part"

    def __init__(self, in_keys) -> None:
        super().__init__(in_keys=in_keys, out_keys=["reward"])

    def part(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> torch.Tensor:
        raise NotImplementedError

    def scalar_part(self, before: Mapping[str, float], after: Mapping[str, float]) -> float:
        """``part`` for one aircraft on Python floats, the Gymnasium twin's fast path
        (:mod:`harv_torchrl.envs.single`): ``before`` and ``after`` map each reward-term name and
        ``"altitude_loss"`` of the states s and s' to a float, ``after`` also ``"recovered"``
        and ``"terminated"`` (bools). A term without it runs the twin on the TorchRL env."""
        raise NotImplementedError

    def _add(self, tensordict, next_tensordict):
        value = self.part(tensordict, next_tensordict)
        next_tensordict.set(("reward_parts", self.part_name), value)
        reward = next_tensordict.get("reward", None)
        next_tensordict.set("reward", value if reward is None else reward + value)
        return next_tensordict

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase):
        return self._add(tensordict, next_tensordict)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        # Offline use (replay buffers): only what ``next`` holds is available.
        return self._add(None, next_tensordict)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Apply to a transition ``td`` with a ``"next"`` entry (e.g. collected data)."""
        self._add(tensordict, tensordict.get("next"))
        return tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = observation_spec.shape
        ref = observation_spec[self.in_keys[0]]
        leaf = Unbounded(shape=ref.shape, device=ref.device, dtype=ref.dtype)
        if "reward_parts" not in observation_spec.keys():
            observation_spec["reward_parts"] = Composite(
                shape=shape, device=observation_spec.device
            )
        observation_spec["reward_parts", self.part_name] = leaf
        return observation_spec

    def _reset(self, tensordict, tensordict_reset):
        ref = tensordict_reset.get(self.in_keys[0])
        tensordict_reset.set(("reward_parts", self.part_name), torch.zeros_like(ref))
        return tensordict_reset
