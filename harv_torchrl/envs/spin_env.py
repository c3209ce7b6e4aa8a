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
import functools

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase

from ..dynamics import HarvParams, default_params, plant_step, rate_bounds, surface_bounds
from ..dynamics.compile import LazyCompiled
from ..dynamics.engine import throttle_thrust
from ..dynamics.state import H
from . import terms as T
from .aircraft import airframe
from .latch import LATCH_KEYS, initial_latch
from .options import OBS_NOISE_STD, EnvOptions
from .period import fly_period
from .resets import ResetSampler
from .specs import env_specs
from .task import CARRIED, command, next_state, noise_draws, observation, observe, step_tail


class HarvSpinEnv(EnvBase):
    """Batched spin-recovery environment (module docstring). Keyword arguments are the fields of
    :class:`EnvOptions` (or pass ``options``); ``initial_states`` ``(num_envs, 13)`` body states
    and ``initial_surfaces`` ``(num_envs, 3)`` for ``reset_mode="states"``; ``params`` the
    nominal airframe (:func:`~harv_torchrl.dynamics.default_params` if not given; each
    aircraft's ``"params"`` scale it); ``dtype`` (float32 default), ``device``, ``seed``. The
    options are also attributes (``env.control_period``)."""

    metadata = {"render_modes": []}
    batch_locked = True

    def __init__(
        self,
        options: EnvOptions | None = None,
        *,
        initial_states: torch.Tensor | None = None,
        initial_surfaces: torch.Tensor | None = None,
        params: HarvParams | None = None,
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
        self._params = default_params(dtype=dtype, device=dev) if params is None else params
        self._lo, self._hi = surface_bounds(dtype=dtype, device=dev)
        self._rate = rate_bounds(dtype=dtype, device=dev)
        self._u_max = torch.maximum(self._lo.abs(), self._hi.abs())
        self._obs_std = torch.tensor(OBS_NOISE_STD, dtype=dtype, device=dev)
        self._plant_step = LazyCompiled(
            plant_step, enabled=bool(opts.compile_plant), mode=opts.compile_plant
        )
        # the rest of the step (outputs, termination, reward terms, latch) compiled with it
        self._tail = LazyCompiled(
            functools.partial(step_tail, opts),
            enabled=bool(opts.compile_plant),
            mode=opts.compile_plant,
            what="the step's outputs",
        )
        self._pool: TensorDictBase | None = None  # fresh starts for partial resets (_reset)
        self._pool_used = torch.zeros(opts.num_envs, dtype=torch.bool, device=dev)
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
        self._pool = None  # drawn from the new generator from the next reset on

    # -- what the env's flight is made of (the single-aircraft path and the benchmarks) -----
    @property
    def params(self) -> HarvParams:
        """The nominal airframe (each aircraft's ``"params"`` scale it)."""
        return self._params

    @property
    def surface_limits(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``(lo, hi)`` ``(3,)``: the surface position limits (rad) commands are clipped to."""
        return self._lo, self._hi

    @property
    def rate_limits(self) -> torch.Tensor:
        """``(3,)`` rad/s: the surface rate limits of the rate-limited actuator."""
        return self._rate

    @property
    def u_max(self) -> torch.Tensor:
        """``(3,)`` rad: the largest deflection magnitude per surface (scales the action terms)."""
        return self._u_max

    @property
    def obs_std(self) -> torch.Tensor:
        """``(8,)``: one standard deviation of the observation noise (``OBS_NOISE_STD``)."""
        return self._obs_std

    def plant_params(self, params: TensorDictBase | None) -> HarvParams:
        """The plant parameters of each aircraft of a state's ``"params"``
        (:func:`.aircraft.airframe`)."""
        return airframe(self._params, params)

    def step_plant(self, x: torch.Tensor, u: torch.Tensor, params: HarvParams) -> torch.Tensor:
        """One plant step of ``dt`` with controls ``u`` ``(N, 4)`` held, through the env's own
        (with ``compile_plant``, compiled) plant step."""
        return self._plant_step(x, u, params, self.dt, method=self.integrator)

    def thrust_lbf(self, state: TensorDictBase) -> torch.Tensor:
        """``(N, 1)`` lbf: each aircraft's thrust in ``state`` (idle, or with the throttle option
        its setting's share of the military power left at its altitude)."""
        idle = state["params", "thrust"].unsqueeze(-1)
        if not self.throttle:
            return idle
        h = state["plant_state"][:, H : H + 1]
        return throttle_thrust(h, idle, state["throttle"], self.max_thrust)

    def set_reference_states(self, states, surfaces, targets, share: float) -> None:
        """Start a ``share`` of the episodes from the given ``(M, 13)`` body states, ``(M, 3)``
        surfaces and ``(M, 3)`` targets (:meth:`.resets.ResetSampler.set_reference`), from
        the next reset on."""
        was = self.resets.reference_share
        self.resets.set_reference(states, surfaces, targets, share)
        if share > 0 or was > 0:  # the pool of fresh starts was drawn without them (or with)
            self._pool = None

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        N = self.num_envs
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict["_reset"].reshape(N)
        if mask is None or bool(mask.all()):
            self._pool = None
            return self._fresh(N)
        # A batch of thousands resets a few aircraft each step; drawing and observing all N
        # for them cost more than the step. So the env keeps a pool of N fresh starts, row i
        # for aircraft i, and returns it: TorchRL's reset takes the masked rows from it and
        # keeps every other row from its input (``_update_during_reset``). The pool is drawn
        # again once an aircraft resets a second time (about every sqrt(N) resets).
        if self._pool is None or bool((mask & self._pool_used).any()):
            self._pool, self._pool_used = self._fresh(N), torch.zeros_like(mask)
        self._pool_used |= mask
        return self._pool.copy()

    def _fresh(self, n: int) -> TensorDictBase:
        """``n`` aircraft at the start of an episode, observed."""
        dev = self.device
        x, surfaces = self.resets.state(n)
        x, surfaces, target = self.resets.reference(x, surfaces, self.resets.target(n))
        zero = torch.zeros(n, 1, dtype=self.dtype, device=dev)
        # a copy, not a view of x: the compiled step tail is specialised on strides, and a
        # partial reset's merge writes contiguous rows
        h0 = x[:, H : H + 1].clone()
        fresh = TensorDict(
            {
                "plant_state": x,
                "surfaces": surfaces,
                "prev_action": surfaces.clone(),
                "pending_action": surfaces.clone(),
                "throttle": zero.clone(),
                "pending_throttle": zero.clone(),
                "target": target,
                "time": zero,
                "h_handover": h0,
                **initial_latch(h0),
                "time_limit": self.resets.time_limits(n),
                "params": self.resets.airframes(n, self._params),
            },
            batch_size=(n,),
            device=dev,
        )
        reason = torch.zeros(n, 1, dtype=torch.int64, device=dev)
        out = observe(
            self.options,
            fresh,
            fresh["surfaces"],
            reason,
            u_max=self._u_max,
            obs_std=self._obs_std,
            rng=self.rng,
        )
        false = torch.zeros(n, 1, dtype=torch.bool, device=dev)
        out.update({"done": false, "terminated": false.clone(), "truncated": false.clone()})
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict["action"]
        if action.dtype != self.dtype or action.device != self.device:
            # e.g. a float64 action into a float32 env: cast, so no output is promoted and the
            # observation stays in its spec on later steps
            action = action.to(device=self.device, dtype=self.dtype)
            tensordict.set("action", action)
        T.check_action(action, self.batch_size, self.throttle, finite=self.validate_actions)
        opts = self.options
        cmd, acting, thr_cmd, thr_acting = command(opts, action, tensordict, self._lo, self._hi)
        x0 = tensordict["plant_state"]
        x, surfaces, throttle = self._integrate(
            x0,
            tensordict["surfaces"],
            tensordict["throttle"],
            acting,
            thr_acting,
            tensordict["params"],
        )
        latch = {k: tensordict[k] for k in LATCH_KEYS}
        tail = self._tail(
            x,
            x0,
            tensordict["time"],
            tensordict["time_limit"],
            latch,
            tensordict["target"],
            tensordict["h_handover"],
            surfaces,
            cmd,
            tensordict["prev_action"],
            throttle,
            self._u_max,
        )
        clean = tail["clean"]
        eps = noise_draws(
            opts, clean.shape[0], rng=self.rng, dtype=clean.dtype, device=clean.device
        )
        obs = observation(opts, clean, eps, self._obs_std)
        state = tensordict.select(*CARRIED).clone(False)
        state.update(
            next_state(
                opts, tail, obs, surfaces=surfaces, cmd=cmd, throttle=throttle, thr_cmd=thr_cmd
            )
        )
        return state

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
            self.plant_params(params_td),
            params_td["thrust"].unsqueeze(-1),
            rate=self._rate,
            lo=self._lo,
            hi=self._hi,
        )
