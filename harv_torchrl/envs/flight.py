"""The one flight loop: N aircraft of a :class:`~.spin_env.HarvSpinEnv` flown by a controller,
sample by sample, open loop (fixed surfaces, knot commands) or closed loop.

:func:`fly` resets the env once and never again: an aircraft whose episode ended (ground,
envelope, time limit) flies on, and the caller decides what its later samples mean. At each
sample it writes the controller's ``"action"`` into the state's tensordict and yields it; the
env then steps on that action. Every flight of the package is this loop:
:func:`harv_torchrl.evaluation.simulate.simulate` (``harv evaluate``, the trainer's seed-spin
evaluation, ``harv optimal``'s replays) and :func:`harv_torchrl.scenario.simulate`
(``harv simulate``, the plant-rate simulator).

Its backends: ``env.step`` for any N, or for one aircraft of a bare env on the CPU the
single-aircraft fast path (:class:`.single.SingleAircraft`: the same task on floats, the
control period on the compiled scalar plant, 20-60x faster at N = 1; a test holds the two to
1e-6 over a 30 s closed-loop flight).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import torch
from tensordict import TensorDictBase

from .spin_env import HarvSpinEnv

#: A controller: a TensorDict module (``td -> td`` writing ``"action"``).
Policy = Callable[[TensorDictBase], TensorDictBase]


def single_aircraft(env) -> bool:
    """Whether :func:`fly` can fly ``env`` on the single-aircraft fast path: one aircraft of a
    bare :class:`HarvSpinEnv` (no transforms) on the CPU."""
    cpu = env.device is None or torch.device(env.device).type == "cpu"
    return isinstance(env, HarvSpinEnv) and env.num_envs == 1 and cpu


def use_fast(env, fast: bool | None) -> bool:
    """Whether :func:`fly` takes the fast path: ``fast``, or where :func:`single_aircraft`
    allows it if ``None``; ``fast=True`` where it does not raise a ``ValueError``."""
    one = single_aircraft(env)
    if fast and not one:
        raise ValueError(
            f"fast=True flies one aircraft of a bare HarvSpinEnv on the CPU; got "
            f"{type(env).__name__} with num_envs={getattr(env, 'num_envs', '?')}"
        )
    return one if fast is None else bool(fast)


class _Steps:
    """``env``'s ``reset()`` and ``step(td)["next"]``."""

    def __init__(self, env) -> None:
        self.env = env

    def reset(self) -> TensorDictBase:
        return self.env.reset()

    def step(self, td: TensorDictBase) -> TensorDictBase:
        return self.env.step(td)["next"]


class _FastSteps(_Steps):
    """The same on :class:`~.single.SingleAircraft` (float64 physics, the entries in the env's
    dtype)."""

    def __init__(self, env: HarvSpinEnv) -> None:
        from .single import SingleAircraft

        super().__init__(env)
        self.aircraft = SingleAircraft(env)

    def reset(self) -> TensorDictBase:
        td = self.env.reset()
        self.aircraft.load(td)
        return td

    def step(self, td: TensorDictBase) -> TensorDictBase:
        self.aircraft.step(td["action"].detach().reshape(-1).double().cpu().numpy())
        return self.aircraft.tensordict()


def fly(
    env, policy: Policy, steps: int, *, fast: bool | None = None, act_last: bool = False
) -> Iterator[tuple[int, TensorDictBase]]:
    """Reset ``env`` and yield ``(k, td)`` for the samples ``k = 0 .. steps``: ``td`` the
    state at sample ``k`` (the reset's, then each step's ``"next"``) with the ``"action"``
    ``policy`` wrote into it (at the last sample only with ``act_last``); the env steps on it
    when the caller asks for the next sample, so breaking out ends the flight there. ``fast``:
    :func:`use_fast`. Gradients and exploration are the caller's (e.g. ``torch.no_grad()``)."""
    runner = _FastSteps(env) if use_fast(env, fast) else _Steps(env)
    td = runner.reset()
    for k in range(steps + 1):
        if k < steps or act_last:
            td = policy(td)
        yield k, td
        if k == steps:
            return
        td = runner.step(td)
