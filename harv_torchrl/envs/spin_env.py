"""``HarvSpinEnv``: N F/A-18 HARV aircraft in one TorchRL ``EnvBase`` (paper section IV).

Task. From a handover state (:mod:`.resets`: the seed spin after its pro-spin hold, a departure
flown into by the plant, a box upset, a per-aircraft mixture, or given states) the policy
commands the surfaces a = [de, da, dr] (rad, paper Table 1 bounds; actions outside are clipped,
the clipped command is ``"applied_action"``). Each control step integrates
``control_period / dt`` RK4 steps with the command held; the surfaces follow it ideally or
through the rate-limited actuator. Thrust is constant (idle), as in the paper; with
``throttle=True`` a 4th action in [0, 1] sets it from idle to military power (lapsed with
density, spooling over ``SPOOL_SECONDS`` with rate-limited actuators), observed as a 12th entry.
Every option is a field of :class:`~harv_torchrl.envs.options.EnvOptions`.

Observation (paper eq. (19)): :data:`~harv_torchrl.dynamics.state.OBSERVATION`, and every plant
output under ``("flight", name)``; ``"privileged"`` adds altitude and the recovered latch, for
a critic (the ground and the latch decide how an episode ends; the policy sees neither).

Reward: ``-failure_penalty`` on a failing step, else 0; the paper's terms are under
``("reward_terms", name)`` and the reward transforms weigh them. Termination: alpha outside
[-14, 90] deg, V outside [60, 1500] ft/s, the ground (see ``ground`` in :mod:`.options`), or a
non-finite state (that row keeps its last finite state). Truncation: ``max_seconds``.

Recovery: ``"recovered"`` latches once the recovered condition has held for ``hold_s``
(:mod:`.latch`); ``"time_to_recover"`` and ``"altitude_lost"`` are then taken where it began
(-1 before). State and airframes travel in the tensordict (``"plant_state"``, ``"params"``,
:mod:`.aircraft`), so a rollout with gradients enabled is differentiable end to end.
"""

from __future__ import annotations

import dataclasses

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase

from ..dynamics import (
    default_params,
    flight_outputs,
    plant_step,
    rate_bounds,
    saturate,
    surface_bounds,
)
from ..dynamics.compile import LazyCompiled
from ..dynamics.engine import throttle_thrust
from ..dynamics.state import OUT, H
from . import terms as T
from .aircraft import airframe
from .latch import initial_latch
from .options import OBS_NOISE_STD, EnvOptions
from .resets import ResetSampler
from .task import CARRIED, env_specs, fly_period, observe


class HarvSpinEnv(EnvBase):
    """Batched spin-recovery environment (module docstring). Keyword arguments are the fields of
    :class:`EnvOptions` (or pass ``options``); ``initial_states`` ``(num_envs, 13)`` body states
    and ``initial_surfaces`` ``(num_envs, 3)`` for ``reset_mode="states"``; ``dtype`` (float32
    default), ``device``, ``seed``. The options are also attributes (``env.control_period``)."""

    metadata = {"render_modes": []}
    batch_locked = True

    def __init__(
        self,
        options: EnvOptions | None = None,
        *,
        initial_states: torch.Tensor | None = None,
        initial_surfaces: torch.Tensor | None = None,
        dtype: torch.dtype = torch.float32,
        device=None,
        seed: int | None = None,
        **kwargs,
    ) -> None:
        opts = EnvOptions(**kwargs) if options is None else dataclasses.replace(options, **kwargs)
        super().__init__(device=device, batch_size=torch.Size([opts.num_envs]))
        self.options, self.dtype = opts, dtype
        for f in dataclasses.fields(opts):
            if f.name != "name":
                setattr(self, f.name, getattr(opts, f.name))
        self.substeps, self.n_act = opts.substeps, 4 if opts.throttle else 3
        dev = self.device
        self.resets = ResetSampler(
            opts,
            initial_states=initial_states,
            initial_surfaces=initial_surfaces,
            dtype=dtype,
            device=dev,
        )
        self._params = default_params(dtype=dtype, device=dev)
        self._lo, self._hi = surface_bounds(dtype=dtype, device=dev)
        self._rate = rate_bounds(dtype=dtype, device=dev)
        self._u_max = torch.maximum(self._lo.abs(), self._hi.abs())
        self._obs_std = torch.tensor(OBS_NOISE_STD, dtype=dtype, device=dev)
        self._plant_step = LazyCompiled(
            plant_step, enabled=bool(opts.compile_plant), mode=opts.compile_plant
        )
        self._make_specs()
        self.set_seed(
            seed if seed is not None else int(torch.empty((), dtype=torch.int64).random_().item())
        )

    def _make_specs(self) -> None:
        specs = env_specs(self.num_envs, self.dtype, self.device, self.throttle, self._lo, self._hi)
        for name, spec in specs.items():
            setattr(self, name, spec)

    def _set_seed(self, seed: int | None) -> None:
        self.rng = torch.Generator(device=self.device)
        self.rng.manual_seed(int(seed) if seed is not None else 0)
        self.resets.rng = self.rng

    def _plant_params(self, params: TensorDictBase):
        return airframe(self._params, params)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        N, dev = self.num_envs, self.device
        x, surfaces = self.resets.state(N)
        zero = torch.zeros(N, 1, dtype=self.dtype, device=dev)
        h0 = x[:, H : H + 1]
        fresh = TensorDict(
            {
                "plant_state": x,
                "surfaces": surfaces,
                "prev_action": surfaces.clone(),
                "pending_action": surfaces.clone(),
                "throttle": zero.clone(),
                "pending_throttle": zero.clone(),
                "target": self.resets.target(N),
                "time": zero,
                "h_handover": h0,
                **initial_latch(h0),
                "time_limit": self.resets.time_limits(N),
                "params": self.resets.airframes(N, self._params),
            },
            batch_size=(N,),
            device=dev,
        )
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict["_reset"].reshape(N)
            old = tensordict.select(*fresh.keys(True, True), strict=False)
            if set(old.keys(True, True)) == set(fresh.keys(True, True)):
                fresh = torch.where(mask, fresh, old)
        reason = torch.zeros(N, 1, dtype=torch.int64, device=dev)
        out = self._observe(fresh, fresh["surfaces"], fresh["surfaces"], reason)
        false = torch.zeros(N, 1, dtype=torch.bool, device=dev)
        out.update({"done": false, "terminated": false.clone(), "truncated": false.clone()})
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict["action"]
        T.check_action(action, self.batch_size, self.throttle, finite=self.validate_actions)
        cmd = saturate(action[..., :3], self._lo, self._hi)
        # With a one-period delay the plant flies the previous command; the new one waits.
        acting = tensordict["pending_action"] if self.action_delay else cmd
        throttle = tensordict["throttle"]
        thr_cmd = throttle
        if self.throttle:
            thr_cmd = action[..., 3:4].nan_to_num(0.0).clamp(0.0, 1.0).expand_as(throttle)
        thr_acting = tensordict["pending_throttle"] if self.action_delay else thr_cmd
        x0 = tensordict["plant_state"]
        x, surfaces, throttle = self._integrate(
            x0, tensordict["surfaces"], throttle, acting, thr_acting, tensordict["params"]
        )
        finite = torch.isfinite(x).all(-1, keepdim=True)
        x = torch.where(finite, x, x0)
        # Time is kept on the grid of whole control periods: float32 time summed step by step
        # drifts (20,000 steps of 0.01 s add up to 199.97 s), which shifted truncation.
        periods = torch.round(tensordict["time"] / self.control_period) + 1
        state = tensordict.select(*CARRIED).clone(False)
        state.update(
            {
                "plant_state": x,
                "surfaces": surfaces,
                "prev_action": cmd,
                "pending_action": cmd,
                "time": periods * self.control_period,
                "throttle": throttle,
                "pending_throttle": thr_cmd,
            }
        )
        y = flight_outputs(x)
        V, alpha, h = (y[:, OUT[k] : OUT[k] + 1] for k in ("V", "alpha", "h"))
        reason = T.termination(V, alpha, h, finite, self.envelope)
        terminated = T.is_failure(reason, tensordict["recovered"], self.ground)
        out = self._observe(state, cmd, tensordict["prev_action"], reason, y, failure=terminated)
        truncated = (
            (periods >= state["time_limit"]) | (reason != int(T.Termination.NONE))
        ) & ~terminated
        out.update(
            {
                "reward": -self.failure_penalty * terminated.to(self.dtype),
                "done": terminated | truncated,
                "terminated": terminated,
                "truncated": truncated,
            }
        )
        return out

    def _integrate(self, x, surfaces, throttle, acting, thr_acting, params_td):
        """One control period of ``substeps`` plant steps with the commands held."""
        return fly_period(
            self._plant_step,
            self.options,
            x,
            surfaces,
            throttle,
            acting,
            thr_acting,
            self._plant_params(params_td),
            params_td["thrust"].unsqueeze(-1),
            rate=self._rate,
            lo=self._lo,
            hi=self._hi,
        )

    def _step_plant(self, x: torch.Tensor, u: torch.Tensor, params) -> torch.Tensor:
        return self._plant_step(x, u, params, self.dt, method=self.integrator)

    def _thrust(self, h: torch.Tensor, idle: torch.Tensor, throttle: torch.Tensor):
        return throttle_thrust(h, idle, throttle, self.max_thrust)  # lbf

    def _observe(self, state, action, prev_action, reason, y=None, failure=None):
        """Outputs, reward terms, the latch and the observations (:func:`.task.observe`)."""
        return observe(
            self.options,
            state,
            action,
            prev_action,
            reason,
            y,
            failure,
            u_max=self._u_max,
            obs_std=self._obs_std,
            rng=self.rng,
        )
