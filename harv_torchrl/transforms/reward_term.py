"""The base of every reward transform: :class:`RewardTerm` adds its part to ``"reward"``.

Parts compose in any order (the env contributes the failure penalty to ``"reward"``) and each is
recorded under ``("reward_parts", part_name)`` for logging. The paper's terms are in
:mod:`.rewards`; a project's own is a subclass named by its ``_target_`` in ``conf/reward``.

A term is written once, as :meth:`RewardTerm.reward` over an array namespace
(:mod:`harv_torchrl.xp`): the TorchRL env runs it on tensors (:meth:`RewardTerm.part`), the
Gymnasium twin's single-aircraft fast path on one aircraft's floats.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import Transform

from ..xp import TORCH

#: The entries of a state a term may read besides its reward terms (``"recovered"`` and
#: ``"terminated"`` of s' only): the altitude lost since handover to now, and to where the
#: recovered condition that holds now began (the latch's measure; to now outside it).
STATE_ENTRIES: frozenset[str] = frozenset(
    ("altitude_loss", "altitude_loss_entry", "recovered", "terminated")
)


def _term(name: str) -> tuple[str, str]:
    return ("reward_terms", name)


class Transition(Mapping):
    """One state of a transition as a term reads it: ``view[name]`` is the reward term ``name``
    (``("reward_terms", name)``) or one of :data:`STATE_ENTRIES`, of a tensordict or of the
    fast path's nested dict of floats."""

    __slots__ = ("data",)

    def __init__(self, data) -> None:
        self.data = data

    def __getitem__(self, name: str):
        if name in STATE_ENTRIES:
            return self.data[name]
        return self.data["reward_terms"][name]

    def __iter__(self):
        return iter(self.data["reward_terms"].keys())

    def __len__(self) -> int:
        return len(self.data["reward_terms"].keys())


class RewardTerm(Transform):
    """A reward term: adds ``self.part(tensordict, next_tensordict)`` (``(N, 1)``) to
    ``"reward"`` and records it under ``("reward_parts", part_name)``.

    Subclass it, call ``super().__init__(in_keys)`` with the entries it reads (e.g.
    ``("reward_terms", "rate_norm")``, the env's :data:`~harv_torchrl.envs.terms.TERM_NAMES`),
    set ``part_name`` and write :meth:`reward`; one entry with its ``_target_`` in
    ``conf/reward/*.yaml`` (or ``+reward.<name>=...`` on the command line) puts it in training
    (docs/plant.md, "Reward terms"). A subclass may override :meth:`part` (tensors only)
    instead; the Gymnasium twin then steps the TorchRL env (:func:`defines_reward`)."""

    part_name: str = "part"

    def __init__(self, in_keys) -> None:
        super().__init__(in_keys=in_keys, out_keys=["reward"])

    def reward(self, xp, before: Mapping | None, after: Mapping):
        """The term of the transition s -> s', written once over the namespace ``xp``
        (:mod:`harv_torchrl.xp`): ``before`` and ``after`` map each reward-term name and
        ``"altitude_loss"`` and ``"altitude_loss_entry"`` of s and s' (``after`` also
        ``"recovered"`` and ``"terminated"``)
        to ``(N, 1)`` tensors with ``xp=TORCH``, to one aircraft's floats and bools with
        ``xp=SCALAR``; ``before`` is ``None`` offline (a replay buffer's ``next`` alone)."""
        raise NotImplementedError

    def part(self, tensordict: TensorDictBase | None, next_tensordict: TensorDictBase):
        """:meth:`reward` on the env's tensors; ``tensordict`` is the transition's state before
        the step (``None`` offline)."""
        before = None if tensordict is None else Transition(tensordict)
        return self.reward(TORCH, before, Transition(next_tensordict))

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


def defines_reward(term) -> bool:
    """Whether ``term`` is a :class:`RewardTerm` whose tensors come from its :meth:`reward`
    (it overrides ``reward`` and not ``part``), so that one aircraft's floats can run it."""
    cls = type(term)
    return (
        isinstance(term, RewardTerm)
        and cls.reward is not RewardTerm.reward
        and cls.part is RewardTerm.part
    )
