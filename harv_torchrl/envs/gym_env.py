"""``gymnasium.make("harv_torchrl/HarvSpin-v0")``: one aircraft, numpy in and out.

A wrapper over :class:`~harv_torchrl.envs.HarvSpinEnv` with ``num_envs=1`` and the same reward
transforms, so the task, its resets, rewards and terminations are those of the TorchRL env. This
is the paper's setup (one Gym env stepped from Python, e.g. by Stable-Baselines3).

Between resets it flies the aircraft on the single-aircraft fast path
(:mod:`harv_torchrl.envs.single`: the compiled scalar plant, and the env's own task and reward
terms run on one aircraft's floats, about 100x faster than a TorchRL step of one aircraft; a
test holds the two to 1e-6 over a 30 s closed-loop flight). ``fast=False`` steps the TorchRL
env itself; a reward transform that defines only ``part`` does so too. Either way the
observation and ``info`` are read from the same entries of the step's next state.

Spaces: observation ``Box(-inf, inf, (11,))`` float32 -- [V, alpha, beta, p, q, r, mu, gamma,
alpha_d, beta_d, mu_d], whose physical ranges are paper Table 1 (unbounded here because the
terminal observation may lie just outside them); action ``Box(low, high, (3,))`` float32 --
[de, da, dr] in rad with the paper's limits. Any action outside them is clipped, in float64
before the float32 rounding: 1e39 (finite in float64, inf in float32) and +/-inf are clipped to
the bound; only NaN is refused (``ValueError``, with ``validate_actions``, the default).
``info`` carries ``termination_reason``, ``recovered``, ``time``, ``altitude_loss``,
``time_to_recover``, ``altitude_lost`` and each reward part.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from tensordict import TensorDict, is_tensor_collection
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.utils import step_mdp

from ..transforms import reward_transforms
from .single import SingleAircraft, scalars, unsupported
from .spin_env import HarvSpinEnv
from .terms import Termination

ENV_ID = "harv_torchrl/HarvSpin-v0"


def clip_action(action, lo, hi, n_act: int, *, validate: bool = True) -> np.ndarray:
    """``action`` as float64 ``(n_act,)`` clipped to the surface bounds ``lo``, ``hi`` (and the
    throttle to [0, 1]) *before* it is rounded to float32, so a finite command too large for
    float32 (1e39) and +/-inf are clipped like any other; only NaN is refused (``validate``),
    as a ``ValueError``. The float32 rounding of an in-range command is kept: it is what the
    TorchRL env flies."""
    a = np.asarray(action, dtype=np.float64).reshape(n_act).copy()
    if validate and np.isnan(a).any():
        raise ValueError(
            f"action must not be NaN; got {[a.tolist()]} at env indices [0] (finite values and "
            "+/-inf are clipped to the action bounds)"
        )
    a[:3] = np.minimum(np.maximum(a[:3], np.asarray(lo)[:3]), np.asarray(hi)[:3])
    if n_act > 3:
        a[3:] = np.minimum(np.maximum(a[3:], 0.0), 1.0)
    return a.astype(np.float32).astype(np.float64)


class HarvSpinGymEnv(gym.Env):
    """Gymnasium twin of :class:`HarvSpinEnv`; keyword arguments go to ``HarvSpinEnv`` except
    ``reward`` (a :func:`~harv_torchrl.transforms.reward_transforms` name), ``reward_options``
    (its keyword arguments, e.g. ``{"altitude": {"weight": 300, "scale_ft": 300}}``) or
    ``transforms`` (reward transforms of your own, replacing both), ``gamma``
    (the shaping discount), ``threads`` and ``fast`` (``None``: the fast path where the reward
    allows it; ``True``: it or an error; ``False``: the TorchRL env)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        *,
        reward: str = "pbrs",
        gamma: float = 0.99,
        threads: int | None = 1,
        reward_options: dict | None = None,
        transforms: list | None = None,
        fast: bool | None = None,
        **env_kwargs: Any,
    ) -> None:
        if threads is not None:
            torch.set_num_threads(threads)
        env_kwargs.setdefault("seed", 0)
        base = HarvSpinEnv(num_envs=1, device="cpu", **env_kwargs)
        if transforms is None:
            stack = reward_transforms(reward, gamma=gamma, **(reward_options or {}))
        else:
            stack = Compose(*transforms)
        self._env = TransformedEnv(base, stack)
        transforms = list(stack)
        why = unsupported(transforms)
        if fast and why is not None:
            raise ValueError(f"fast=True, but the single-aircraft path cannot run it: {why}")
        use_fast = why is None if fast is None else bool(fast)
        self._fast = SingleAircraft(base, transforms) if use_fast else None
        lo, hi = base.action_spec.space.low[0], base.action_spec.space.high[0]
        self.action_space = gym.spaces.Box(
            lo.numpy().astype(np.float32), hi.numpy().astype(np.float32), dtype=np.float32
        )
        n_obs = base.observation_spec["observation"].shape[-1]  # 11, or 12 with the throttle
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float32)
        self._n_act = base.n_act
        self._validate = bool(base.validate_actions)
        self._bounds = (lo.double().numpy(), hi.double().numpy())
        self._td: TensorDict | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._env.set_seed(seed)
        self._td = self._env.reset()
        if self._fast is not None:
            self._fast.load(self._td)
        state = scalars(self._td)
        return self._obs(state), self._info(state)

    @property
    def fast(self) -> bool:
        """Whether steps run on the single-aircraft fast path."""
        return self._fast is not None

    def step(self, action):
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        # clipped here, once, for both paths (the envs themselves refuse non-finite commands)
        a64 = clip_action(action, *self._bounds, self._n_act, validate=self._validate)
        if self._fast is not None:
            nxt, reward, parts = self._fast.step(a64)
        else:
            a = torch.as_tensor(a64.astype(np.float32).reshape(1, self._n_act))
            self._td.set("action", a)
            out = self._env.step(self._td)
            nxt = scalars(out["next"])
            reward, parts = nxt["reward"], None
            self._td = step_mdp(out, keep_other=True)
        info = self._info(nxt, parts)
        return self._obs(nxt), reward, nxt["terminated"], nxt["truncated"], info

    @staticmethod
    def _obs(state) -> np.ndarray:
        return np.asarray(state["observation"], dtype=np.float32)

    @staticmethod
    def _info(state, parts=None) -> dict[str, Any]:
        """``info`` of a state (the env's tensordict, its :func:`~.single.scalars`, or the fast
        path's) and its reward parts (by default the state's ``"reward_parts"``)."""
        if is_tensor_collection(state):
            state = scalars(state)
        if parts is None:
            parts = state.get("reward_parts", {})
        info = {
            "termination_reason": Termination(state["termination_reason"]).name.lower(),
            "recovered": state["recovered"],
            "time": state["time"],
            "altitude_loss": state["altitude_loss"],
            "time_to_recover": state["time_to_recover"],
            "altitude_lost": state["altitude_lost"],
            "applied_action": state["applied_action"],
        }
        info.update({f"reward/{k}": v for k, v in parts.items()})
        return info
