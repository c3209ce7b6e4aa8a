"""Recovery controllers on one interface: batched policy modules (tensordict in, ``"action"``
(N, 3) rad out) usable as the ``policy`` of ``HarvSpinEnv.rollout``.

:func:`make_controller` parses a spec: ``smc``, ``pare``, ``neutral``, ``prospin`` or
``rl=<run dir | policy file>`` (a run directory's ``best_policy.pt`` where it has one, else
its ``policy.pt``). Gains of ``smc`` and ``pare`` are constructor keyword arguments
(``make_controller("smc", **cfg)`` with a Hydra/dict config).
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from .fixed import FixedSurfaces, neutral, pro_spin
from .pare import PareController
from .rl import RLController
from .sliding_mode import SlidingModeController
from .switching import SpinSwitchController

_FACTORIES: dict[str, Callable[..., torch.nn.Module]] = {
    "smc": SlidingModeController,
    "pare_smc": SpinSwitchController,
    "pare": PareController,
    "neutral": neutral,
    "prospin": pro_spin,
}
#: Names :func:`make_controller` accepts (``rl`` needs ``=<path>``).
CONTROLLER_NAMES: tuple[str, ...] = (*_FACTORIES, "rl=<path>")


def make_controller(spec: str, **kwargs) -> torch.nn.Module:
    """The controller named by ``spec`` (keyword arguments go to its constructor).

    Raises ``ValueError`` naming the bad spec and the allowed ones;
    :class:`~harv_torchrl.policies.checkpoint.CheckpointError` when an ``rl=`` path does not hold
    a policy.
    """
    name, sep, arg = str(spec).strip().partition("=")
    if name == "rl":
        if not sep or not arg:
            raise ValueError(f"controller {spec!r}: rl needs a path, rl=<run dir | policy file>")
        return RLController(path=arg, **kwargs)
    if sep or name not in _FACTORIES:
        raise ValueError(f"unknown controller {spec!r}; choose from {', '.join(CONTROLLER_NAMES)}")
    return _FACTORIES[name](**kwargs)


def parse_controllers(text: str) -> list[str]:
    """``"smc,pare,rl=runs/a"`` -> ``["smc", "pare", "rl=runs/a"]`` (empty items rejected)."""
    specs = [s.strip() for s in str(text).split(",")]
    if not specs or any(not s for s in specs):
        raise ValueError(f"--controllers {text!r} has an empty item; e.g. smc,pare,rl=<run dir>")
    return specs


def controller_names(specs: list[str]) -> dict[str, str]:
    """A display name per spec: ``rl`` for one ``rl=<path>``, the specs themselves when two
    would share a name (``rl=a,rl=b``), so no controller's results overwrite another's."""
    names = {spec: "rl" if spec.startswith("rl=") else spec for spec in specs}
    if len(set(names.values())) < len(names):
        return {spec: spec for spec in specs}
    return names


__all__ = [
    "CONTROLLER_NAMES",
    "FixedSurfaces",
    "PareController",
    "RLController",
    "SlidingModeController",
    "controller_names",
    "make_controller",
    "parse_controllers",
]
