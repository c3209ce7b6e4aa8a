"""``HarvSpinEnv``: N F/A-18 HARV aircraft in one TorchRL ``EnvBase`` (paper section IV).

Task. After the pro-spin hold (reset mode ``spin``), from a departure flown into by the plant
(``departure``, :mod:`~harv_torchrl.envs.departures`), from a random upset (``upset``), from a
per-aircraft mixture of the three (``mixed``, weights ``mixture``) or from given states
(``states``: row i of ``initial_states`` for aircraft i, the benchmark's fixed sets), the
policy commands the surfaces a = [de, da, dr] (rad, bounds of paper Table 1; actions outside are
clipped, and the clipped command is logged as ``"applied_action"``). Each control step integrates
``control_period / dt`` plant steps of dt = 0.01 s (RK4) with the command held; surfaces follow
it ideally or through the rate-limited actuator. Thrust is constant (idle by default), as in the
paper; with ``throttle=True`` a 4th action, the throttle in [0, 1], sets thrust from idle to
military power (:data:`~harv_torchrl.dynamics.params.MILITARY_THRUST_LBF` lapsed with density;
spooling over ``SPOOL_SECONDS`` with ``actuator="rate_limited"``), the applied throttle is
``"throttle"`` and the policy observes it as a 12th entry.

Observation (paper eq. (19), Table 1): ``[V, alpha, beta, p, q, r, mu, gamma, alpha_d, beta_d,
mu_d]`` (ft/s, rad, rad/s). Every plant output is also under ``("flight", name)``.
``"privileged"`` appends altitude (ft) and the recovered latch (0/1): state the policy is not
given but a critic may use (an asymmetric actor-critic), since the ground and the latch decide
how an episode ends.

Domain randomisation (all off by default): ``param_spread`` (per-aircraft aerodynamic, mass
and inertia factors), ``actuator="rate_limited"``, ``obs_noise`` (Gaussian noise on the policy's
observation, a multiple of :data:`OBS_NOISE_STD`; the ``privileged`` critic input stays clean)
and ``action_delay=1`` (each command takes effect one control period late).

Reward. The env's own ``"reward"`` is ``-failure_penalty`` on the step that leaves the envelope
and 0 otherwise; the paper's terms are emitted under ``("reward_terms", name)``
(:data:`~harv_torchrl.envs.terms.TERM_NAMES`) and weighted by the reward transforms.

Termination (``"terminated"``, with ``"termination_reason"``): alpha outside [-14, 90] deg, V
outside [60, 1500] ft/s, altitude below 0, or a non-finite state (``numerical``: that row keeps
its last finite state so the others are unaffected). Truncation: ``max_seconds`` of flight after
handover (default 200 s, the paper's 20,000 steps).

The ground. Trimmed flight at alpha_d with idle thrust is a glide that reaches the ground in any
case, and altitude is not observed (paper Table 1). ``ground="terminate"`` (default) makes every
ground impact a failure, which in training punishes the goal itself (policies learn to fly below
alpha_d, where the glide is flatter). ``"truncate"`` ends the episode there without a penalty
(``termination_reason`` still ``GROUND``), which removes the reason to pull out of the dive at
all. ``"truncate_recovered"`` (training default) is a failure only before the recovered latch: a
crash during the recovery costs the failure penalty, the glide after it does not.

Recovery bookkeeping: ``"recovered"`` latches once the recovered condition
(:class:`~harv_torchrl.envs.terms.RecoveryCriteria`) has held for ``hold_s``;
``"time_to_recover"`` and ``"altitude_lost"`` then give the time since handover and the altitude
lost at the moment that held condition began (-1 before).

State and parameters travel in the tensordict (``"plant_state"``, ``("params", ...)``), so a
rollout with gradients enabled is differentiable end to end.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Literal

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from ..dynamics import (
    IDLE_THRUST_LBF,
    MILITARY_THRUST_LBF,
    SPOOL_SECONDS,
    THRUST_LAPSE,
    body_to_wind,
    default_params,
    density,
    flight_outputs,
    plant_step,
    rate_bounds,
    rate_limited,
    saturate,
    surface_bounds,
    wind_to_body,
)
from ..dynamics.params import column_names
from ..dynamics.state import (
    OBSERVED,
    OUT,
    OUTPUTS,
    PAPER_STATE,
    POS,
    RATES,
    TARGET,
    H,
    observation_layout,
    privileged_layout,
)
from . import terms as T
from .departures import DepartureDistribution, departure_bank
from .initial_conditions import S0_NOISE_STD, UpsetDistribution, sample_upsets, spin_bank
from .seed import PRO_SPIN_SURFACES

ResetMode = Literal["spin", "upset", "departure", "mixed", "states"]
RESET_MODES: tuple[str, ...] = ("spin", "upset", "departure", "mixed", "states")
#: Sources a ``mixed`` reset draws from.
MIXTURE_SOURCES: tuple[str, ...] = ("spin", "departure", "upset")
#: One standard deviation of the observation noise (``obs_noise=1``) on V (ft/s), alpha, beta
#: (rad), p, q, r (rad/s), mu, gamma (rad): air-data and inertial sensor grade.
OBS_NOISE_STD: tuple[float, ...] = (2.0, 0.5 * math.pi / 180, 0.5 * math.pi / 180, 0.01, 0.01,
                                    0.01, 1.0 * math.pi / 180, 0.5 * math.pi / 180)
Actuator = Literal["ideal", "rate_limited"]
GroundMode = Literal["terminate", "truncate", "truncate_recovered"]
GROUND_MODES: tuple[str, ...] = ("terminate", "truncate", "truncate_recovered")
#: ``compile_plant`` values: off, on (inductor's default mode) or a ``torch.compile`` mode
#: ("reduce-overhead" adds CUDA graphs on a GPU).
COMPILE_MODES = (False, True, "default", "reduce-overhead", "max-autotune",
                 "max-autotune-no-cudagraphs")
_PARAM_KEYS = ("mass", "Ixx", "Iyy", "Izz", "Ixz", "thrust", "coef_scale")


def _choice(name: str, value: str, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ValueError(f"{name}={value!r} is not one of {allowed}")
    return value


class HarvSpinEnv(EnvBase):
    """Batched spin-recovery environment; see the module docstring for the task.

    Keyword Args:
        num_envs: number of aircraft N (batch size ``(N,)``).
        reset_mode: ``"spin"`` (seed scenario handover), ``"departure"`` (a bank of departures),
            ``"upset"`` (random box upsets), ``"mixed"`` or ``"states"`` (module docstring).
        target_alpha: fixed alpha_d in rad (0.3 is the paper's evaluation) or ``None`` to sample
            it uniformly in ``target_alpha_range`` (rad; paper: [-5, 40] deg) at each reset.
        control_period: seconds between actions (a multiple of ``dt``).
        max_seconds: episode length after handover, s.
        failure_penalty: reward on the failing step is ``-failure_penalty`` (paper: 1000).
        actuator: ``"ideal"`` (saturation only) or ``"rate_limited"``.
        handover_noise: scale of Gaussian noise added to the handover state in wind axes, as a
            multiple of ``S0_NOISE_STD`` (0 = the exact bank state).
        bank_size, bank_noise: rows of the precomputed handover bank and the s0 noise they were
            started from (row 0 is always the noise-free seed handover).
        upsets: the :class:`UpsetDistribution` of mode ``upset`` (or a dict of its fields).
        departures: the :class:`DepartureDistribution` of mode ``departure`` (or a dict).
        departure_bank_size, departure_seed: rows of the departure bank and its generator seed
            (training uses seed 0; the benchmark's held-out sets use other seeds).
        mixture: weights of ``{"spin", "departure", "upset"}`` for mode ``mixed`` (normalised).
        initial_states: ``(num_envs, 13)`` body states of mode ``states``;
            ``initial_surfaces`` ``(num_envs, 3)`` the surfaces they start with (default 0).
        obs_noise: observation noise, a multiple of :data:`OBS_NOISE_STD` (0 = none).
        throttle: add the throttle (0 idle .. 1 military power) as a 4th action (module
            docstring); ``max_thrust`` lbf at sea level.
        action_delay: 0, or 1 to apply each command one control period late.
        param_spread: relative half-width of per-aircraft uniform perturbations,
            ``{"coef": .., "mass": .., "inertia": ..}`` (robustness studies; default none).
        hold_seconds: pro-spin hold before handover (paper: 30 s).
        recovery, envelope: :class:`RecoveryCriteria` and :class:`Envelope`.
        thrust: constant engine thrust, lbf.
        dtype, device, seed: tensor dtype (float32 default), device, RNG seed.
        validate_actions: raise on non-finite actions (one host sync per step).
        stagger_start: give each aircraft's *first* episode a random length, uniform in
            [1, max_seconds / control_period] control periods, so that the N episodes do not
            start and end in lockstep (training: each collected batch then mixes all phases of
            the recovery). Later episodes last ``max_seconds``. ``"time_limit"`` holds the
            current episode's limit in control periods.
        ground: ``"terminate"`` (ground impact is a failure), ``"truncate"`` (it ends the
            episode without a penalty) or ``"truncate_recovered"`` (a failure unless the
            aircraft had already recovered); see the module docstring.
        compile_plant: integrate with a ``torch.compile``-d plant step (compiled on the first step,
            tens of seconds on a CPU; falls back to eager with a warning if compilation fails):
            ``True`` or a ``torch.compile`` mode (:data:`COMPILE_MODES`; on a GPU
            ``"reduce-overhead"`` replays the step as a CUDA graph).
    """

    metadata = {"render_modes": []}
    batch_locked = True

    def __init__(
        self, *, num_envs: int = 1, reset_mode: ResetMode = "spin",
        target_alpha: float | None = None, target_alpha_range: tuple[float, float] = (
            -5.0 * torch.pi / 180, 40.0 * torch.pi / 180),
        control_period: float = 0.05, dt: float = 0.01, max_seconds: float = 200.0,
        failure_penalty: float = 1000.0, actuator: Actuator = "ideal",
        integrator: Literal["rk4", "euler"] = "rk4", handover_noise: float = 0.0,
        bank_size: int = 64, bank_noise: float = 1.0,
        upsets: UpsetDistribution | dict = UpsetDistribution(), param_spread: dict | None = None,
        departures: DepartureDistribution | dict = DepartureDistribution(),
        departure_bank_size: int = 2048, departure_seed: int = 0,
        mixture: dict | None = None, initial_states: torch.Tensor | None = None,
        initial_surfaces: torch.Tensor | None = None, obs_noise: float = 0.0,
        action_delay: int = 0, throttle: bool = False, max_thrust: float = MILITARY_THRUST_LBF,
        hold_seconds: float = 30.0, recovery: T.RecoveryCriteria = T.RecoveryCriteria(),
        envelope: T.Envelope = T.Envelope(), thrust: float = IDLE_THRUST_LBF,
        dtype: torch.dtype = torch.float32, device: torch.device | str | None = None,
        seed: int | None = None, validate_actions: bool = True,
        compile_plant: bool | str = False,
        stagger_start: bool = False,
        ground: GroundMode = "terminate",
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.reset_mode = _choice("reset_mode", reset_mode, RESET_MODES)
        self.actuator = _choice("actuator", actuator, ("ideal", "rate_limited"))
        self.integrator = _choice("integrator", integrator, ("rk4", "euler"))
        self.ground = _choice("ground", ground, GROUND_MODES)
        substeps = control_period / dt
        if dt <= 0 or control_period <= 0 or abs(substeps - round(substeps)) > 1e-6:
            raise ValueError(f"control_period={control_period} must be a positive multiple of "
                             f"dt={dt}")
        if max_seconds <= 0:
            raise ValueError(f"max_seconds must be > 0, got {max_seconds}")
        if action_delay not in (0, 1):
            raise ValueError(f"action_delay must be 0 or 1 control periods, got {action_delay}")
        if not isinstance(throttle, bool):
            raise ValueError(f"throttle must be true or false, got {throttle!r}")
        if not (max_thrust >= thrust and math.isfinite(max_thrust)):
            raise ValueError(f"max_thrust={max_thrust} lbf must be finite and >= the idle "
                             f"thrust {thrust} lbf")
        if not (obs_noise >= 0 and math.isfinite(obs_noise)):
            raise ValueError(f"obs_noise must be a finite number >= 0, got {obs_noise}")
        if isinstance(upsets, dict) or hasattr(upsets, "keys"):
            upsets = UpsetDistribution(**{k: tuple(v) for k, v in dict(upsets).items()})
        departures = DepartureDistribution.from_config(departures)
        weights = None
        if reset_mode == "mixed":
            mix = dict(mixture or {"spin": 1.0, "departure": 1.0, "upset": 1.0})
            unknown = sorted(set(mix) - set(MIXTURE_SOURCES))
            if unknown:
                raise ValueError(f"mixture keys {unknown} are not among {MIXTURE_SOURCES}")
            weights = [float(mix.get(k, 0.0)) for k in MIXTURE_SOURCES]
            if any(not (w >= 0 and math.isfinite(w)) for w in weights) or sum(weights) <= 0:
                raise ValueError(f"mixture weights must be >= 0 with a positive sum, got {mix}")
        if reset_mode == "states":
            if initial_states is None or tuple(initial_states.shape) != (num_envs, 13):
                got = None if initial_states is None else tuple(initial_states.shape)
                raise ValueError(f"reset_mode='states' needs initial_states of shape "
                                 f"({num_envs}, 13) body states, got {got}")
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.num_envs, self.dtype = num_envs, dtype
        self.dt, self.substeps = dt, round(substeps)
        self.control_period, self.max_seconds = control_period, max_seconds
        self.target_alpha, self.target_alpha_range = target_alpha, target_alpha_range
        self.failure_penalty, self.handover_noise = failure_penalty, handover_noise
        self.upsets, self.recovery, self.envelope = upsets, recovery, envelope
        self.thrust, self.validate_actions = thrust, validate_actions
        self.departures, self.obs_noise, self.action_delay = departures, obs_noise, action_delay
        self.throttle, self.max_thrust = throttle, float(max_thrust)
        self._rho0 = float(density(torch.zeros((), dtype=torch.float64)))  # sea level
        self.n_act = 4 if throttle else 3
        spread = {"coef": 0.0, "mass": 0.0, "inertia": 0.0} | dict(param_spread or {})
        unknown = set(spread) - {"coef", "mass", "inertia"}
        if unknown:
            raise ValueError(f"param_spread keys {sorted(unknown)} not in coef, mass, inertia")
        self.param_spread = spread

        dev = self.device
        self._params = default_params(dtype=dtype, device=dev)
        self._lo, self._hi = surface_bounds(dtype=dtype, device=dev)
        self._rate = rate_bounds(dtype=dtype, device=dev)
        self._u_max = torch.maximum(self._lo.abs(), self._hi.abs())
        self._pro_spin = torch.tensor(PRO_SPIN_SURFACES, dtype=dtype, device=dev)
        self._noise_std = torch.tensor(S0_NOISE_STD, dtype=dtype, device=dev)
        self._obs_std = torch.tensor(OBS_NOISE_STD, dtype=dtype, device=dev)
        self._bank = self._dep_bank = self._dep_surfaces = None
        self._mix = (torch.tensor(weights, dtype=torch.float64, device=dev) / sum(weights)
                     if weights is not None else None)
        if self.reset_mode in ("spin", "mixed"):
            noise = tuple(v * bank_noise for v in S0_NOISE_STD)
            self._bank = spin_bank(bank_size, hold=hold_seconds, dt=dt, noise=noise,
                                   dtype=dtype, device=dev)
        if self.reset_mode in ("departure", "mixed"):
            x, u = departure_bank(departure_bank_size, departures, seed=departure_seed, dt=dt,
                                  dtype=dtype, device=dev)
            self._dep_bank, self._dep_surfaces = x, u[:, :3]
        self._given = self._given_surfaces = None
        if self.reset_mode == "states":
            self._given = initial_states.to(dtype=dtype, device=dev)
            self._given_surfaces = (torch.zeros(num_envs, 3, dtype=dtype, device=dev)
                                    if initial_surfaces is None else
                                    initial_surfaces.to(dtype=dtype, device=dev).expand(
                                        num_envs, 3))
        self._plant_step = plant_step
        self._stagger_pending = stagger_start
        if compile_plant not in COMPILE_MODES:
            raise ValueError(f"compile_plant={compile_plant!r} is not one of {COMPILE_MODES}")
        self._compile_pending = bool(compile_plant)
        self._compile_mode = compile_plant
        self._make_specs()
        self.set_seed(seed if seed is not None else int(torch.empty((), dtype=torch.int64)
                                                          .random_().item()))

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        N, dt, dev = self.num_envs, self.dtype, self.device

        def vec(n):
            return Unbounded(shape=(N, n), dtype=dt, device=dev)

        scalar = vec(1)
        n_obs = len(observation_layout(self.throttle))
        self.observation_spec = Composite(
            observation=vec(n_obs),
            privileged=vec(len(privileged_layout(self.throttle))), throttle=scalar.clone(),
            pending_throttle=scalar.clone(),
            flight=Composite({k: scalar.clone() for k in OUTPUTS}, shape=(N,)),
            reward_terms=Composite({k: scalar.clone() for k in T.TERM_NAMES}, shape=(N,)),
            plant_state=vec(13), surfaces=vec(3), prev_action=vec(3), applied_action=vec(3),
            pending_action=vec(3),
            target=vec(3), time=scalar.clone(), h_handover=scalar.clone(),
            cond_time=scalar.clone(), cond_start_t=scalar.clone(), cond_start_h=scalar.clone(),
            altitude_loss=scalar.clone(), time_to_recover=scalar.clone(),
            altitude_lost=scalar.clone(), time_limit=scalar.clone(),
            recovered=Categorical(2, shape=(N, 1), dtype=torch.bool, device=dev),
            termination_reason=Categorical(len(T.Termination), shape=(N, 1), dtype=torch.int64,
                                           device=dev),
            params=Composite(
                {k: Unbounded(shape=(N, len(column_names())) if k == "coef_scale" else (N,),
                              dtype=dt, device=dev) for k in _PARAM_KEYS}, shape=(N,)),
            shape=(N,),
        )
        lo, hi = self._lo, self._hi
        if self.throttle:
            lo, hi = torch.cat((lo, lo.new_zeros(1))), torch.cat((hi, hi.new_ones(1)))
        n = self.n_act
        self.action_spec = Bounded(low=lo.expand(N, n), high=hi.expand(N, n), shape=(N, n),
                                   dtype=dt, device=dev)
        self.reward_spec = Unbounded(shape=(N, 1), dtype=dt, device=dev)
        flag = Categorical(2, shape=(N, 1), dtype=torch.bool, device=dev)
        self.done_spec = Composite(done=flag, terminated=flag.clone(), truncated=flag.clone(),
                                   shape=(N,))

    def _periods(self, seconds: float) -> int:
        """Control periods needed to cover ``seconds`` (the first whole count reaching it)."""
        return math.ceil(seconds / self.control_period - 1e-6)

    def _set_seed(self, seed: int | None) -> None:
        self.rng = torch.Generator(device=self.device)
        self.rng.manual_seed(int(seed) if seed is not None else 0)

    # ------------------------------------------------------------------ reset
    def _sample_params(self, N: int) -> TensorDict:
        p, dt, dev, s = self._params, self.dtype, self.device, self.param_spread

        def spread(width, shape=(N,)):
            u = torch.rand(shape, generator=self.rng, device=dev, dtype=dt)
            return 1.0 + width * (2.0 * u - 1.0)

        inertia = spread(s["inertia"])
        return TensorDict({
            "mass": p.mass * spread(s["mass"]),
            "Ixx": p.Ixx * inertia, "Iyy": p.Iyy * inertia, "Izz": p.Izz * inertia,
            "Ixz": p.Ixz * inertia,
            "thrust": torch.full((N,), self.thrust, dtype=dt, device=dev),
            "coef_scale": spread(s["coef"], (N, len(column_names()))),
        }, batch_size=(N,), device=dev)

    def _sample_state(self, N: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Initial body states ``(N, 13)`` and the surfaces they start with ``(N, 3)``."""
        dev, dt = self.device, self.dtype
        zeros = torch.zeros(N, 3, dtype=dt, device=dev)
        mode = self.reset_mode
        if mode == "states":
            return self._given.clone(), self._given_surfaces.clone()
        if mode == "upset":
            return sample_upsets(N, self.rng, self.upsets, dtype=dt, device=dev), zeros
        if mode == "departure":
            return self._sample_departures(N)
        if mode == "spin":
            return self._sample_spin(N), self._pro_spin.expand(N, 3).clone()
        src = torch.multinomial(self._mix, N, replacement=True, generator=self.rng)
        x_s, x_d = self._sample_spin(N), self._sample_departures(N)
        x_u = sample_upsets(N, self.rng, self.upsets, dtype=dt, device=dev)
        pick = [(src == i)[:, None] for i in range(3)]
        x = torch.where(pick[0], x_s, torch.where(pick[1], x_d[0], x_u))
        u = torch.where(pick[0], self._pro_spin.expand(N, 3), torch.where(pick[1], x_d[1], zeros))
        return x, u

    def _sample_departures(self, N: int) -> tuple[torch.Tensor, torch.Tensor]:
        idx = torch.randint(self._dep_bank.shape[0], (N,), generator=self.rng, device=self.device)
        return self._perturb(self._dep_bank[idx]), self._dep_surfaces[idx]

    def _sample_spin(self, N: int) -> torch.Tensor:
        idx = torch.randint(self._bank.shape[0], (N,), generator=self.rng, device=self.device)
        return self._perturb(self._bank[idx])

    def _perturb(self, x: torch.Tensor) -> torch.Tensor:
        """``handover_noise`` x :data:`S0_NOISE_STD` Gaussian noise on the wind-axis state."""
        N = x.shape[0]
        if self.handover_noise > 0:
            xw = body_to_wind(x)
            n = len(PAPER_STATE)  # noise on [V .. gamma]; heading and altitude kept
            eps = torch.randn(N, n, generator=self.rng, device=self.device, dtype=self.dtype)
            xw = torch.cat((xw[:, :n] + self.handover_noise * self._noise_std * eps, xw[:, n:]),
                           -1)
            x = torch.cat((wind_to_body(xw)[:, :POS.start], x[:, POS]), -1)  # position kept
        return x

    def _sample_target(self, N: int) -> torch.Tensor:
        target = torch.zeros(N, 3, dtype=self.dtype, device=self.device)
        if self.target_alpha is None:
            lo, hi = self.target_alpha_range
            u = torch.rand(N, generator=self.rng, device=self.device, dtype=self.dtype)
            target[:, TARGET.index("alpha_d")] = lo + (hi - lo) * u
        else:
            target[:, TARGET.index("alpha_d")] = self.target_alpha
        return target

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        N = self.num_envs
        x, surfaces = self._sample_state(N)
        zero = torch.zeros(N, 1, dtype=self.dtype, device=self.device)
        h0 = x[:, H:H + 1]
        fresh = TensorDict({
            "plant_state": x, "surfaces": surfaces, "prev_action": surfaces.clone(),
            "pending_action": surfaces.clone(), "throttle": zero.clone(),
            "pending_throttle": zero.clone(),
            "target": self._sample_target(N), "time": zero, "h_handover": h0,
            "cond_time": zero - 1, "cond_start_t": zero.clone(), "cond_start_h": h0.clone(),
            "time_to_recover": zero - 1, "altitude_lost": zero - 1,
            "recovered": torch.zeros(N, 1, dtype=torch.bool, device=self.device),
            "time_limit": self._time_limits(N),
            "params": self._sample_params(N),
        }, batch_size=(N,), device=self.device)
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict["_reset"].reshape(N)
            old = tensordict.select(*fresh.keys(True, True), strict=False)
            if set(old.keys(True, True)) == set(fresh.keys(True, True)):
                fresh = torch.where(mask, fresh, old)
        reason = torch.zeros(N, 1, dtype=torch.int64, device=self.device)
        out = self._observe(fresh, fresh["surfaces"], fresh["surfaces"], reason)
        false = torch.zeros(N, 1, dtype=torch.bool, device=self.device)
        out.update({"done": false, "terminated": false.clone(), "truncated": false.clone()})
        return out

    # ------------------------------------------------------------------ step
    def _time_limits(self, N: int) -> torch.Tensor:
        full = self._periods(self.max_seconds)
        limit = torch.full((N, 1), float(full), dtype=self.dtype, device=self.device)
        if self._stagger_pending:
            self._stagger_pending = False
            limit = torch.randint(1, full + 1, (N, 1), generator=self.rng, device=self.device
                                  ).to(self.dtype)
        return limit

    def _plant_params(self, params: TensorDictBase):
        return dataclasses.replace(
            self._params, mass=params["mass"], Ixx=params["Ixx"], Iyy=params["Iyy"],
            Izz=params["Izz"], Ixz=params["Ixz"], coef_scale=params["coef_scale"])

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict["action"]
        if self.validate_actions and not torch.isfinite(action).all():
            bad = (~torch.isfinite(action).all(-1)).nonzero().flatten().tolist()
            raise ValueError(
                f"action must be finite; got {action[bad].tolist()} at env indices {bad}")
        if action.shape[-1:] != (self.n_act,) or action.shape[:-1] not in ((), self.batch_size):
            names = "[de, da, dr, throttle]" if self.throttle else "[de, da, dr] rad"
            raise ValueError(f"action must have shape ({self.num_envs}, {self.n_act}) {names}, "
                             f"got {tuple(action.shape)}")
        cmd = saturate(action[..., :3], self._lo, self._hi)
        # With a one-period delay the plant flies the previous command; the new one waits.
        acting = tensordict["pending_action"] if self.action_delay else cmd
        x0 = tensordict["plant_state"]
        params = self._plant_params(tensordict["params"])
        idle = tensordict["params", "thrust"].unsqueeze(-1)
        throttle = tensordict["throttle"]
        if self.throttle:
            thr_cmd = action[..., 3:4].nan_to_num(0.0).clamp(0.0, 1.0).expand_as(throttle)
            thr_acting = tensordict["pending_throttle"] if self.action_delay else thr_cmd
        surfaces, x = tensordict["surfaces"], x0
        for _ in range(self.substeps):
            if self.actuator == "ideal":
                surfaces = acting
            else:
                surfaces = rate_limited(surfaces, acting, self._rate, self.dt, self._lo,
                                        self._hi)
            thrust = idle
            if self.throttle:
                throttle = (thr_acting if self.actuator == "ideal" else throttle + (
                    thr_acting - throttle).clamp(-self.dt / SPOOL_SECONDS,
                                                 self.dt / SPOOL_SECONDS))
                thrust = self._thrust(x[:, H:H + 1], idle, throttle)
            x = self._step_plant(x, torch.cat((surfaces, thrust), -1), params)
        finite = torch.isfinite(x).all(-1, keepdim=True)
        x = torch.where(finite, x, x0)

        # Time is kept on the grid of whole control periods: float32 time summed step by step
        # drifts (20,000 steps of 0.01 s add up to 199.97 s), which shifted truncation.
        periods = torch.round(tensordict["time"] / self.control_period) + 1
        state = tensordict.select("target", "h_handover", "cond_time", "cond_start_t",
                                  "cond_start_h", "time_to_recover", "altitude_lost",
                                  "recovered", "time_limit", "params").clone(False)
        state.update({"plant_state": x, "surfaces": surfaces, "prev_action": cmd,
                      "pending_action": cmd, "time": periods * self.control_period,
                      "throttle": throttle,
                      "pending_throttle": thr_cmd if self.throttle else throttle})
        wind = flight_outputs(x)
        V, alpha, h = (wind[:, OUT[k]:OUT[k] + 1] for k in ("V", "alpha", "h"))
        reason = T.termination(V, alpha, h, finite, self.envelope)
        terminated = self._is_failure(reason, tensordict["recovered"])
        out = self._observe(state, cmd, tensordict["prev_action"], reason, wind,
                            failure=terminated)
        truncated = ((periods >= state["time_limit"]) | (reason != int(T.Termination.NONE))
                     ) & ~terminated
        out.update({
            "reward": -self.failure_penalty * terminated.to(self.dtype),
            "done": terminated | truncated, "terminated": terminated, "truncated": truncated,
        })
        return out

    def _thrust(self, h: torch.Tensor, idle: torch.Tensor, throttle: torch.Tensor
                ) -> torch.Tensor:
        """Thrust (lbf) at altitude ``h`` ft for a throttle in [0, 1]: idle plus that share of
        the military power still available there (``max_thrust (rho / rho_0) ** 0.7``)."""
        sigma = density(h) / self._rho0
        available = (self.max_thrust * sigma**THRUST_LAPSE).clamp_min(idle)
        return idle + throttle * (available - idle)

    def _is_failure(self, reason: torch.Tensor, recovered: torch.Tensor) -> torch.Tensor:
        """Which episode ends are failures (the others truncate); ``recovered`` is the latch
        before this step."""
        failure = reason != int(T.Termination.NONE)
        ground = reason == int(T.Termination.GROUND)
        if self.ground == "truncate":
            failure = failure & ~ground
        elif self.ground == "truncate_recovered":
            failure = failure & ~(ground & recovered)
        return failure

    def _step_plant(self, x: torch.Tensor, u: torch.Tensor, params) -> torch.Tensor:
        if self._compile_pending:
            self._compile_pending = False
            mode = None if self._compile_mode in (True, "default") else self._compile_mode
            compiled = torch.compile(plant_step, dynamic=False, mode=mode)
            try:
                out = compiled(x, u, params, self.dt, method=self.integrator)
            except Exception as err:  # no C++ compiler, unsupported backend, ...
                warnings.warn(f"torch.compile of the plant step failed ({type(err).__name__}: "
                              f"{err}); integrating eagerly", stacklevel=2)
            else:
                self._plant_step = compiled
                return out
        return self._plant_step(x, u, params, self.dt, method=self.integrator)

    def _observe(self, state: TensorDictBase, action: torch.Tensor, prev_action: torch.Tensor,
                 reason: torch.Tensor, y: torch.Tensor | None = None,
                 failure: torch.Tensor | None = None) -> TensorDictBase:
        """Outputs, reward terms and recovery bookkeeping of a (post-step) state; ``y`` is
        ``flight_outputs(plant_state)`` when the caller already has it, ``failure`` whether the
        step failed (default: any termination reason)."""
        x = state["plant_state"]
        y = flight_outputs(x) if y is None else y
        flight = {k: y[:, i : i + 1] for i, k in enumerate(OUTPUTS)}
        target = state["target"]
        if failure is None:
            failure = reason != int(T.Termination.NONE)
        terms = T.reward_terms(
            x[:, RATES], flight["alpha"], flight["beta"], flight["mu"], target, state["surfaces"],
            action, prev_action, self._u_max, failure,
            sink_rate=-flight["V"] * torch.sin(flight["gamma"]))
        cond = T.in_recovered_condition(terms, self.recovery)
        t, h = state["time"], flight["h"]
        # cond_time: seconds the condition has held (0 at its first sample), -1 outside it.
        prev = state["cond_time"]
        held = torch.where(prev >= 0, torch.round(prev / self.control_period) + 1,
                           torch.zeros_like(prev))
        cond_time = torch.where(cond, held * self.control_period, -torch.ones_like(t))
        entering = cond & (prev < 0)
        cond_start_t = torch.where(entering, t, state["cond_start_t"])
        cond_start_h = torch.where(entering, h, state["cond_start_h"])
        newly = cond & (held >= self._periods(self.recovery.hold_s)) & ~state["recovered"]
        h0 = state["h_handover"]
        recovered = state["recovered"] | newly
        extra = (state["throttle"],) if self.throttle else ()
        n = len(OBSERVED)
        clean = torch.cat((y[:, :n], target, *extra), -1)
        obs = clean
        if self.obs_noise > 0:
            eps = torch.randn(y.shape[0], n, generator=self.rng, device=self.device,
                              dtype=self.dtype)
            obs = torch.cat((y[:, :n] + self.obs_noise * self._obs_std * eps, target, *extra),
                            -1)
        state.update({
            "observation": obs,
            "privileged": torch.cat((clean, h, recovered.to(h.dtype)), -1),
            "flight": flight, "reward_terms": terms,
            "applied_action": action, "cond_time": cond_time,
            "cond_start_t": cond_start_t, "cond_start_h": cond_start_h,
            "recovered": recovered,
            "time_to_recover": torch.where(newly, cond_start_t, state["time_to_recover"]),
            "altitude_lost": torch.where(newly, h0 - cond_start_h, state["altitude_lost"]),
            "altitude_loss": h0 - h, "termination_reason": reason,
        })
        return state
