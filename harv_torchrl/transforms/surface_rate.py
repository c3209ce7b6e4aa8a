"""Surface-rate actions: the policy commands how fast each surface moves, not where it goes.

With ``net.action=rate`` the policy's action is a surface rate ``a`` (rad/s, within the
actuator's rate limits ``R``: stabilator 40, aileron 100, rudder 82 deg/s) and the command the
plant flies is the last one moved by a control period's worth of it, inside the position limits::

    u_k = clip(u_{k-1} + clip(a_k, -R, R) * T, lo, hi)

so the commanded surfaces are a continuous, rate-bounded path whatever the network does, and a
command can only reverse as fast as the real actuator can (the rate-limited actuator then
follows it exactly). The policy observes that integrator state, ``u_{k-1} / u_max`` per surface
(the env's ``"prev_action"``, the command last applied), appended to its ``"observation"`` and to
the critic's ``"privileged"`` input, so the task stays Markov. A smoothness option built into
the action parametrisation: the surface total variation over a flight is ``T * sum |a_k|``.

The option does two things: it bounds how fast the command moves, and it shows the policy its
last command. ``net.action=position_observed`` keeps only the second: a position policy (the
paper's action) that observes its last command the same way (:class:`LastCommandObservation`,
the observation part of the transform alone). With it the
default reward's action-rate term, a function of the last command, becomes a function of what
the policy sees.

Written once, three ways: the pure maps (:func:`rate_command`, :func:`rate_label`,
:func:`with_commands`), the TorchRL transforms (:func:`command_transform`:
:class:`LastCommandObservation`, :class:`SurfaceRateAction`) in training's env, before the
observation normaliser (the env itself stays a position env: reward terms, the benchmark and
every baseline see position commands), and
:func:`~harv_torchrl.policies.networks.command_policy`, which flies such a policy in any position
env (evaluation, the validation split, the exported policy's controller).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite
from torchrl.envs.transforms import Transform

from ..dynamics import rate_bounds, surface_bounds

#: ``net.action``: what the policy's action means and whether it observes its last command:
#: surface positions (rad, the paper's), surface positions with the last command observed, or
#: surface rates (rad/s, this module; the last command observed).
ACTIONS: tuple[str, ...] = ("position", "position_observed", "rate")
#: The names (and unit) of the entries :func:`with_commands` appends.
COMMAND_NAMES: tuple[str, ...] = ("de_cmd", "da_cmd", "dr_cmd")
COMMAND_UNIT = "1 (of the largest deflection)"
#: The largest ``net.rate_scale`` (times the actuator's rate limits).
MAX_RATE_SCALE = 100.0


def limits(*, dtype=torch.float32, device=None, rate_scale: float = 1.0) -> dict[str, torch.Tensor]:
    """``lo``, ``hi`` (rad), ``u_max`` (rad, the largest deflection magnitude) and ``rate``
    (rad/s: the actuator's rate limits times ``rate_scale``) of the three surfaces, ``(3,)``
    each."""
    lo, hi = surface_bounds(dtype=dtype, device=device)
    return {
        "lo": lo,
        "hi": hi,
        "u_max": torch.maximum(lo.abs(), hi.abs()),
        "rate": rate_bounds(dtype=dtype, device=device) * float(rate_scale),
    }


def rate_command(prev, rate, period: float, lim: dict) -> torch.Tensor:
    """The surface command ``(..., 3)`` rad after one control period of ``period`` s at the
    surface ``rate`` (rad/s, clipped to the rate limits) from the last command ``prev``."""
    a = torch.maximum(torch.minimum(rate, lim["rate"]), -lim["rate"])
    return torch.maximum(torch.minimum(prev + a * period, lim["hi"]), lim["lo"])


def rate_label(command, prev, period: float, lim: dict) -> torch.Tensor:
    """The rate (rad/s, within the rate limits) that moves ``prev`` toward the position
    ``command`` in one control period: a position controller's action as a rate policy's
    label (the warm start's teacher, the optimiser's demonstrations). A command farther than
    one period at the rate limit gets the limit, as the rate-limited actuator would fly it."""
    a = (command - prev) / period
    return torch.maximum(torch.minimum(a, lim["rate"]), -lim["rate"])


def with_commands(obs, prev, lim: dict) -> torch.Tensor:
    """``obs`` with the last command ``prev`` in units of the largest deflection appended."""
    return torch.cat((obs, prev / lim["u_max"]), -1)


class LastCommandObservation(Transform):
    """The last command in the policy's inputs (``net.action=position_observed``, and the
    observation part of :class:`SurfaceRateAction`): the ``"observation"`` and ``"privileged"``
    of a :class:`~harv_torchrl.envs.HarvSpinEnv` gain its ``"prev_action"`` in units of each
    surface's largest deflection (:func:`with_commands`); the action is unchanged. Stack it
    before the observation normaliser."""

    KEYS = ("observation", "privileged")
    #: the ``net.action`` this transform implements
    action = "position_observed"

    def __init__(self) -> None:
        super().__init__(in_keys=[], out_keys=[])
        self.rate_scale = 1.0
        self._lim: dict | None = None

    def lim(self, ref: torch.Tensor) -> dict:
        """:func:`limits` in ``ref``'s dtype and on its device."""
        lim = self._lim
        if lim is None or lim["lo"].dtype != ref.dtype or lim["lo"].device != ref.device:
            self._lim = limits(dtype=ref.dtype, device=ref.device, rate_scale=self.rate_scale)
        return self._lim

    def command(self, prev, action, lim: dict) -> torch.Tensor:
        """The position command the env flies for the policy's ``action`` after the last
        command ``prev``: the action itself (a position)."""
        return action

    def label(self, target, prev, lim: dict) -> torch.Tensor:
        """The action that flies toward the position command ``target`` from ``prev`` (a
        teacher's or the optimiser's command as this policy's label): the target itself."""
        return target

    def student(self, obs, prev, target) -> tuple[torch.Tensor, torch.Tensor]:
        """A position controller's command ``target`` at raw observation ``obs`` as this
        policy's ``(input, label)``: the observation with the last command ``prev`` appended
        (:func:`with_commands`) and :meth:`label`."""
        lim = self.lim(obs)
        return with_commands(obs, prev, lim), self.label(target, prev, lim)

    def _extend(self, td: TensorDictBase) -> TensorDictBase:
        prev = td.get("prev_action")
        lim = self.lim(prev)
        for key in self.KEYS:
            if key in td.keys():
                td.set(key, with_commands(td.get(key), prev, lim))
        return td

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return self._extend(next_tensordict)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase):
        return self._extend(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        for key in self.KEYS:
            if key in observation_spec.keys():
                spec = observation_spec[key]
                shape = (*spec.shape[:-1], spec.shape[-1] + 3)
                observation_spec[key] = spec.__class__(
                    shape=shape, dtype=spec.dtype, device=spec.device
                )
        return observation_spec

    def transform_action_spec(self, action_spec):
        if isinstance(action_spec, Composite):  # the full action spec
            action_spec["action"] = self.transform_action_spec(action_spec["action"])
            return action_spec
        if action_spec.shape[-1] != 3:
            raise ValueError(
                f"net.action={self.action} needs the three surfaces as the action, got an "
                f"action of {action_spec.shape[-1]} (env.throttle=true is not available with "
                f"net.action={self.action})"
            )
        return action_spec


class SurfaceRateAction(LastCommandObservation):
    """The rate action on a :class:`~harv_torchrl.envs.HarvSpinEnv` (module docstring): its
    action spec becomes the rate limits, its ``"observation"`` and ``"privileged"`` gain the
    last command (:class:`LastCommandObservation`), and each action is turned into the position
    command the env flies (:func:`rate_command`, from the input's ``"prev_action"``) before the
    step. The rollout keeps the policy's rate as ``"action"``; the env's ``"applied_action"`` is
    the position it flew. Stack it before the observation normaliser. ``control_period`` in s;
    ``rate_scale`` (``net.rate_scale``) multiplies the actuator's rate limits: above 1 the
    command may run ahead of a rate-limited actuator, as a position command does, and move
    ideal surfaces faster than the real ones."""

    action = "rate"

    def __init__(self, control_period: float, rate_scale: float = 1.0) -> None:
        super().__init__()
        if not control_period > 0:
            raise ValueError(f"control_period={control_period!r} must be > 0 s")
        if not 0 < rate_scale <= MAX_RATE_SCALE:
            raise ValueError(f"rate_scale={rate_scale!r} must be in (0, {MAX_RATE_SCALE}]")
        self.control_period, self.rate_scale = float(control_period), float(rate_scale)

    def command(self, prev, action, lim: dict) -> torch.Tensor:
        """The rate ``action`` integrated over a control period from ``prev``
        (:func:`rate_command`)."""
        return rate_command(prev, action, self.control_period, lim)

    def label(self, target, prev, lim: dict) -> torch.Tensor:
        """The rate that reaches ``target`` from ``prev`` in a control period, cut at the
        limit (:func:`rate_label`)."""
        return rate_label(target, prev, self.control_period, lim)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        rate = tensordict.get("action")
        prev = tensordict.get("prev_action").to(rate.dtype)
        return tensordict.set("action", self.command(prev, rate, self.lim(rate)))

    def transform_action_spec(self, action_spec):
        action_spec = super().transform_action_spec(action_spec)
        if isinstance(action_spec, Composite):
            return action_spec
        rate = self.lim(action_spec.space.low)["rate"].expand(action_spec.shape)
        return Bounded(
            low=-rate, high=rate, shape=action_spec.shape, dtype=action_spec.dtype,
            device=action_spec.device,
        )  # fmt: skip


def command_transform(
    action: str, control_period: float, rate_scale: float = 1.0
) -> LastCommandObservation | None:
    """The transform that gives a position env the action ``action`` (``net.action``): none
    for ``"position"``, :class:`LastCommandObservation` or :class:`SurfaceRateAction`."""
    if action not in ACTIONS:
        raise ValueError(f"net.action={action!r} is not one of {ACTIONS}")
    if action == "rate":
        return SurfaceRateAction(control_period, rate_scale)
    return LastCommandObservation() if action == "position_observed" else None


def find_command_transform(env) -> LastCommandObservation | None:
    """The :class:`LastCommandObservation` (or :class:`SurfaceRateAction`) among a
    ``TransformedEnv``'s transforms, if any: its ``action`` is the env's ``net.action``."""
    transform = getattr(env, "transform", None)
    if transform is None:
        return None
    return next((m for m in transform.modules() if isinstance(m, LastCommandObservation)), None)


__all__ = [
    "ACTIONS",
    "COMMAND_NAMES",
    "COMMAND_UNIT",
    "MAX_RATE_SCALE",
    "LastCommandObservation",
    "SurfaceRateAction",
    "command_transform",
    "find_command_transform",
    "limits",
    "rate_command",
    "rate_label",
    "with_commands",
]
