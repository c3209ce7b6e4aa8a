"""One aircraft of the task on floats: the N = 1 backend of the Gymnasium twin and of the flight
loop (:mod:`.flight`, so ``harv evaluate``'s seed spin and the trainer's seed-spin evaluation).

:class:`SingleAircraft` steps the one aircraft of a :class:`~.spin_env.HarvSpinEnv` with
``num_envs=1`` between its resets. The control period runs on the compiled scalar plant
(:func:`harv_torchrl.dynamics.single.fly_period`); everything else a step does is the env's own
task (:mod:`.task`: the command, the termination, the reward terms, the recovered latch, the
observation) and the reward transforms' :meth:`~harv_torchrl.transforms.RewardTerm.reward`, run
on one aircraft's floats (``xp=SCALAR``, :mod:`harv_torchrl.xp`) instead of tensors.

Its state is the env's tensordict as a nested dict of floats, bools and float64 arrays
(:func:`scalars`), and :meth:`SingleAircraft.tensordict` turns it back into the env's
``step(...)["next"]``. Resets, and the observation-noise draws, stay with the env and its
generator, so an episode's start is the env's own. The tests hold a flight here to the batched
env to 1e-6 over a 30 s closed-loop flight. Any env option is supported; a reward transform
that defines only ``part`` is not (:func:`unsupported`; the twin then steps the TorchRL env).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase, is_tensor_collection

from ..dynamics import SPOOL_SECONDS
from ..dynamics import single as plant
from ..dynamics.atmosphere import density
from ..transforms.reward_term import Transition, defines_reward
from ..xp import SCALAR
from . import task
from .latch import LATCH_KEYS


def unsupported(transforms: Sequence) -> str | None:
    """Why these reward transforms cannot run on one aircraft's floats (``None``: they can)."""
    for t in transforms:
        if not defines_reward(t):
            return f"{type(t).__name__} defines part, not reward(xp, before, after)"
    return None


def scalars(td: TensorDictBase, dtype=None) -> dict[str, Any]:
    """One aircraft's tensordict (batch ``(1,)``) as a nested dict: each per-aircraft scalar a
    Python ``float``, ``bool`` or ``int``, each vector a NumPy array (of ``dtype`` if given)."""
    out: dict[str, Any] = {}
    for key, value in td.items():
        if is_tensor_collection(value):
            out[key] = scalars(value, dtype)
        elif value[0].numel() == 1:
            out[key] = value.reshape(-1)[0].item()
        else:
            a = value[0].detach().cpu().numpy()
            out[key] = a.astype(dtype) if dtype is not None else a.copy()
    return out


def _outputs(x: np.ndarray) -> np.ndarray:
    y = np.empty(13)
    plant.outputs(x, y)
    return y


def _numpy(t: torch.Tensor) -> np.ndarray:
    return t.detach().double().cpu().numpy().copy()


class SingleAircraft:
    """The state of one aircraft of ``env`` (``num_envs=1``, on the CPU) as floats, and its
    step. ``load(td)`` takes the state of a reset tensordict (after the reward transforms'
    reset); ``step(action)`` returns ``(state, reward, parts)``: the next state as the env's
    entries (:func:`scalars` of ``step(...)["next"]`` of the base env), the reward with the
    ``transforms``' parts, and each part by name."""

    def __init__(self, env, transforms: Sequence = ()) -> None:
        why = unsupported(transforms)
        if why is not None:
            raise ValueError(f"the single-aircraft path cannot run this reward: {why}")
        if env.num_envs != 1:
            raise ValueError(f"the single-aircraft path flies num_envs=1, got {env.num_envs}")
        self.env, self.opts, self.transforms = env, env.options, list(transforms)
        self.k_nominal, self.table = plant.constants(env.params)
        self.lo, self.hi = (_numpy(t) for t in env.surface_limits)
        self.rate, self.u_max = _numpy(env.rate_limits), _numpy(env.u_max)
        self.obs_std = _numpy(env.obs_std)
        self.rho0 = float(density(torch.zeros((), dtype=torch.float64)))
        self.state: dict[str, Any] = {}
        self._template: TensorDictBase | None = None
        self._layout: tuple | None = None
        self._last: dict | None = None

    # -- state ----------------------------------------------------------------------------
    def load(self, td: TensorDictBase) -> None:
        """Take the aircraft's state from a (reset) tensordict of the env."""
        env = self.env
        self._template = td.select(
            *env.full_observation_spec.keys(True, True),
            *env.full_state_spec.keys(True, True),
            *env.full_done_spec.keys(True, True),
        )
        s = self.state = scalars(self._template, np.float64)
        p, o = s["params"], self.opts
        k = self.k_nominal.copy()
        for name in ("mass", "Ixx", "Iyy", "Izz", "Ixz"):
            k[plant.CONSTANTS.index(name)] = p[name]
        if env.params.principal_axes:
            k[plant.CONSTANTS.index("Ixz")] = 0.0
        # fly_period's arguments after the state and commands: this airframe and the options
        self._period = (
            p["thrust"],
            k,
            self.table,
            p["coef_scale"],
            o.dt,
            o.substeps,
            o.integrator == "euler",
            o.actuator == "rate_limited",
            o.throttle,
            self.rate,
            self.lo,
            self.hi,
            o.max_thrust,
            o.dt / SPOOL_SECONDS,
            self.rho0,
        )
        self._last = None

    # -- step -----------------------------------------------------------------------------
    def step(self, action: np.ndarray):
        o, s = self.opts, self.state
        a = np.asarray(action, dtype=np.float32).astype(np.float64).reshape(self.env.n_act)
        if o.validate_actions and not math.isfinite(a.sum()):
            raise ValueError(f"action must be finite; got {[a.tolist()]} at env indices [0]")
        cmd, acting, thr_cmd, thr_acting = task.command(o, a, s, self.lo, self.hi, xp=SCALAR)
        x0 = s["plant_state"]
        x, surfaces, throttle = plant.fly_period(
            x0, s["surfaces"], s["throttle"], acting, thr_acting, *self._period
        )
        tail = task.step_tail(
            o,
            x,
            x0,
            s["time"],
            s["time_limit"],
            {k: s[k] for k in LATCH_KEYS},
            s["target"],
            s["h_handover"],
            surfaces,
            cmd,
            s["prev_action"],
            throttle,
            self.u_max,
            xp=SCALAR,
            outputs=_outputs,
        )
        eps = task.noise_draws(o, 1, rng=self.env.rng, dtype=self.env.dtype)
        if eps is not None:
            eps = eps.double().numpy()[0]
        obs = task.observation(o, tail["clean"], eps, self.obs_std, xp=SCALAR)
        nxt = task.next_state(
            o, tail, obs, surfaces=surfaces, cmd=cmd, throttle=throttle, thr_cmd=thr_cmd, xp=SCALAR
        )
        before, after = Transition(s), Transition(nxt)
        reward, parts = nxt["reward"], {}
        for term in self.transforms:
            part = parts[term.part_name] = term.reward(SCALAR, before, after)
            reward = reward + part
        s.update(nxt)
        self._last = nxt
        return s, float(reward), parts

    def tensordict(self) -> TensorDictBase:
        """The env's ``step(...)["next"]`` of the last :meth:`step` as a new tensordict in the
        env's dtype (every entry of the base env's, its reward without the transforms): what
        a controller reads and the flight loop records. The numbers go to torch in one
        conversion (split into views); the entries a step does not write (target, airframe,
        limits) are the reset's tensors, as in the env."""
        if self._last is None:
            raise RuntimeError("tensordict() needs a step() after load()")
        if self._layout is None:
            self._layout = self._make_layout()
        paths, sizes, flags, carried = self._layout
        flat: list[float] = []
        for path in paths:
            v = _get(self.state, path)
            if isinstance(v, np.ndarray):
                flat.extend(v.tolist())
            else:
                flat.append(v)
        parts = torch.tensor(flat, dtype=self.env.dtype).view(1, -1).split(sizes, -1)
        out: dict[str, Any] = {k: self._template.get(k) for k in carried}
        for path, value in zip(paths, parts):
            _put(out, path, value)
        for path, dtype in flags:
            _put(out, path, torch.tensor([[_get(self.state, path)]], dtype=dtype))
        t = self._template
        return TensorDict(out, batch_size=t.batch_size, device=t.device)

    def _make_layout(self):
        """Where :meth:`tensordict` puts the numbers: the float entries a step writes (key
        paths and sizes), its flags and codes (with their dtypes), the carried keys."""
        written = _leaves(self._last)
        spec = self._specs()
        paths, sizes, flags = [], [], []
        for path in written:
            dtype = spec[path]
            if dtype.is_floating_point:
                paths.append(path)
                sizes.append(np.size(_get(self.state, path)))
            else:
                flags.append((path, dtype))
        tops = {p[0] for p in written}
        carried = [k for k in self._template.keys() if k not in tops]
        return paths, sizes, flags, carried

    def _specs(self) -> dict:
        env = self.env
        out = {}
        for spec in (
            env.full_observation_spec,
            env.full_state_spec,
            env.full_done_spec,
            env.full_reward_spec,
        ):
            for key in spec.keys(True, True):
                path = key if isinstance(key, tuple) else (key,)
                out[path] = spec[key].dtype
        return out


def _leaves(d: dict, prefix: tuple = ()) -> list[tuple]:
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out.extend(_leaves(v, prefix + (k,)))
        else:
            out.append(prefix + (k,))
    return out


def _get(d: dict, path: tuple):
    for k in path:
        d = d[k]
    return d


def _put(out: dict, path: tuple, value) -> None:
    for k in path[:-1]:
        out = out.setdefault(k, {})
    out[path[-1]] = value
