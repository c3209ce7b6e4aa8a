"""Every option of :class:`~harv_torchrl.envs.HarvSpinEnv` in one frozen, validated dataclass.

``HarvSpinEnv(**kwargs)`` builds ``EnvOptions(**kwargs)`` (a bad value raises a ``ValueError``
naming it and what is allowed, an unknown key a ``TypeError``); ``cfg.env`` of
``conf/env/*.yaml`` holds the same keys.

The ground. Trimmed flight at alpha_d with idle thrust is a glide that reaches the ground in any
case, and altitude is not observed (paper Table 1). ``ground="terminate"`` (default) makes every
ground impact a failure, which in training punishes the goal itself (policies learn to fly below
alpha_d, where the glide is flatter). ``"truncate"`` ends the episode there without a penalty
(``termination_reason`` still ``GROUND``), which removes the reason to pull out of the dive at
all. ``"truncate_recovered"`` (training default) is a failure only before the recovered latch: a
crash during the recovery costs the failure penalty, the glide after it does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from ..checks import Limit, check_value
from ..dynamics import IDLE_THRUST_LBF, MILITARY_THRUST_LBF
from .departures import DepartureDistribution
from .initial_conditions import UpsetDistribution
from .terms import Envelope, RecoveryCriteria

ResetMode = Literal["spin", "upset", "departure", "mixed", "states"]
RESET_MODES: tuple[str, ...] = ("spin", "upset", "departure", "mixed", "states")
#: Sources a ``mixed`` reset draws from.
MIXTURE_SOURCES: tuple[str, ...] = ("spin", "departure", "upset")
Actuator = Literal["ideal", "rate_limited"]
GroundMode = Literal["terminate", "truncate", "truncate_recovered"]
GROUND_MODES: tuple[str, ...] = ("terminate", "truncate", "truncate_recovered")
#: ``compile_plant`` values: off, on (inductor's default mode) or a ``torch.compile`` mode
#: ("reduce-overhead" adds CUDA graphs on a GPU).
COMPILE_MODES = (
    False,
    True,
    "default",
    "reduce-overhead",
    "max-autotune",
    "max-autotune-no-cudagraphs",
)
_SPREAD_KEYS = ("coef", "mass", "inertia")
#: One standard deviation of the observation noise (``obs_noise=1``) on V (ft/s), alpha, beta
#: (rad), p, q, r (rad/s), mu, gamma (rad): air-data and inertial sensor grade.
OBS_NOISE_STD: tuple[float, ...] = (
    2.0,
    0.5 * math.pi / 180,
    0.5 * math.pi / 180,
    0.01,
    0.01,
    0.01,
    1.0 * math.pi / 180,
    0.5 * math.pi / 180,
)


#: Type and range of the numeric and boolean options (``check_value``), checked first.
LIMITS: tuple[Limit, ...] = (
    ("num_envs", "int", 1, 1_000_000, False),
    ("control_period", "num", 0, 10, True),
    ("dt", "num", 0, 1, True),
    ("max_seconds", "num", 0, 3_600, True),
    ("failure_penalty", "num", 0, 1e6, False),
    ("handover_noise", "num", 0, 100, False),
    ("bank_size", "int", 1, 1_000_000, False),
    ("bank_noise", "num", 0, 100, False),
    ("hold_seconds", "num", 0, 300, False),
    ("thrust", "num", 0, 50_000, False),
    ("obs_noise", "num", 0, 100, False),
    ("action_delay", "int", 0, 1, False),
    ("throttle", "bool", None, None, False),
    ("max_thrust", "num", 0, 100_000, True),
    ("departure_bank_size", "int", 1, 1_000_000, False),
    ("departure_seed", "int", 0, 2**63 - 1, False),
    ("validate_actions", "bool", None, None, False),
    ("stagger_start", "bool", None, None, False),
)


#: alpha (rad) the aerodynamic data covers, -14..90 deg: where a target alpha_d may lie.
ALPHA_DATA_RAD: tuple[float, float] = (-14.0 * math.pi / 180, 90.0 * math.pi / 180)


def _choice(name: str, value, allowed: tuple) -> None:
    if value not in allowed:
        raise ValueError(f"{name}={value!r} is not one of {allowed}")


@dataclass(frozen=True)
class EnvOptions:
    """The options of a :class:`~harv_torchrl.envs.HarvSpinEnv` (the env's module docstring
    describes the task).

    - ``num_envs``: aircraft N (batch size ``(N,)``).
    - ``reset_mode``: ``"spin"`` (seed scenario handover), ``"departure"`` (a bank of
      departures), ``"upset"`` (random box upsets), ``"mixed"`` (per aircraft, weights
      ``mixture`` of ``{"spin", "departure", "upset"}``, normalised) or ``"states"`` (given
      states, the benchmark's fixed sets).
    - ``target_alpha``: fixed alpha_d in rad (0.3 is the paper's evaluation) or ``None`` to draw
      it uniformly in ``target_alpha_range`` (rad; paper: [-5, 40] deg) at each reset.
    - ``control_period``: seconds between actions (a multiple of ``dt``, the RK4 step);
      ``max_seconds``: episode length after handover; ``failure_penalty``: the failing step's
      reward is minus this (paper: 1000).
    - ``actuator``: ``"ideal"`` (saturation only) or ``"rate_limited"``; ``integrator``.
    - ``handover_noise``: Gaussian noise on the handover state in wind axes, a multiple of
      ``S0_NOISE_STD`` (0 = the exact bank state); ``bank_size``, ``bank_noise``: rows of the
      spin handover bank and the s0 noise they start from (row 0 is the noise-free seed);
      ``hold_seconds``: the pro-spin hold (paper: 30 s).
    - ``upsets``: the :class:`UpsetDistribution` of mode ``upset``; ``departures``: the
      :class:`DepartureDistribution` of mode ``departure`` (dicts of their fields are
      accepted); ``departure_bank_size``, ``departure_seed``: that bank's rows and generator
      seed (training uses seed 0; the benchmark's held-out sets use others).
    - Domain randomisation (all off by default): ``param_spread`` ``{"coef", "mass",
      "inertia"}``, relative half-widths of per-aircraft uniform factors; ``obs_noise``, a
      multiple of ``OBS_NOISE_STD`` on the policy's observation (the ``privileged`` critic input
      stays clean); ``action_delay`` 0 or 1 control period.
    - ``throttle``: the throttle (0 idle .. 1 military power, ``max_thrust`` lbf at sea level)
      as a 4th action; ``thrust``: the constant (idle) thrust, lbf.
    - ``recovery``, ``envelope``: :class:`RecoveryCriteria` and :class:`Envelope`.
    - ``validate_actions``: raise on non-finite actions (one host sync per step).
    - ``compile_plant``: integrate with a ``torch.compile``-d plant step (compiled on the first
      step, tens of seconds on a CPU; eager with a warning if that fails): ``True`` or a mode of
      :data:`COMPILE_MODES`.
    - ``stagger_start``: each aircraft's *first* episode lasts a random number of control
      periods in [1, max_seconds / control_period], so that the N episodes do not start and
      end in lockstep (training: each batch mixes all phases of the recovery).
    - ``ground``: ``"terminate"``, ``"truncate"`` or ``"truncate_recovered"`` (module
      docstring).
    """

    num_envs: int = 1
    reset_mode: ResetMode = "spin"
    target_alpha: float | None = None
    target_alpha_range: tuple[float, float] = (-5.0 * math.pi / 180, 40.0 * math.pi / 180)
    control_period: float = 0.05
    dt: float = 0.01
    max_seconds: float = 200.0
    failure_penalty: float = 1000.0
    actuator: Actuator = "ideal"
    integrator: Literal["rk4", "euler"] = "rk4"
    handover_noise: float = 0.0
    bank_size: int = 64
    bank_noise: float = 1.0
    upsets: UpsetDistribution = UpsetDistribution()
    param_spread: dict | None = None
    departures: DepartureDistribution = DepartureDistribution()
    departure_bank_size: int = 2048
    departure_seed: int = 0
    mixture: dict | None = None
    obs_noise: float = 0.0
    action_delay: int = 0
    throttle: bool = False
    max_thrust: float = MILITARY_THRUST_LBF
    hold_seconds: float = 30.0
    recovery: RecoveryCriteria = RecoveryCriteria()
    envelope: Envelope = Envelope()
    thrust: float = IDLE_THRUST_LBF
    validate_actions: bool = True
    compile_plant: bool | str = False
    stagger_start: bool = False
    ground: GroundMode = "terminate"
    #: the config group's label (``conf/env/<name>.yaml``); informational only.
    name: str = "custom"
    #: ``mixture`` weights in :data:`MIXTURE_SOURCES` order (mode ``mixed``; not normalised).
    mixture_weights: tuple[float, ...] | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        def put(name, value):
            object.__setattr__(self, name, value)

        for key, kind, lo, hi, lo_open in LIMITS:
            check_value(key, getattr(self, key), kind, lo, hi, lo_open)
        lo, hi = ALPHA_DATA_RAD
        if self.target_alpha is not None:
            check_value("target_alpha", self.target_alpha, "num", lo, hi)
        rng = self.target_alpha_range
        if not isinstance(rng, (list, tuple)) or len(rng) != 2:
            raise ValueError(f"target_alpha_range must be [low, high] in rad, got {rng!r}")
        for i, v in enumerate(rng):
            check_value(f"target_alpha_range[{i}]", v, "num", lo, hi)
        if rng[0] > rng[1]:
            raise ValueError(f"target_alpha_range={list(rng)} has low > high")
        _choice("reset_mode", self.reset_mode, RESET_MODES)
        _choice("actuator", self.actuator, ("ideal", "rate_limited"))
        _choice("integrator", self.integrator, ("rk4", "euler"))
        _choice("ground", self.ground, GROUND_MODES)
        _choice("compile_plant", self.compile_plant, COMPILE_MODES)
        sub = self.control_period / self.dt if self.dt > 0 else math.nan
        if self.dt <= 0 or self.control_period <= 0 or abs(sub - round(sub)) > 1e-6:
            raise ValueError(
                f"control_period={self.control_period} must be a positive multiple of dt={self.dt}"
            )
        if not (self.max_thrust >= self.thrust and math.isfinite(self.max_thrust)):
            raise ValueError(
                f"max_thrust={self.max_thrust} lbf must be finite and >= the idle "
                f"thrust {self.thrust} lbf"
            )
        if not isinstance(self.upsets, UpsetDistribution):
            put("upsets", UpsetDistribution(**{k: tuple(v) for k, v in dict(self.upsets).items()}))
        put("departures", DepartureDistribution.from_config(self.departures))
        put("target_alpha_range", tuple(self.target_alpha_range))
        spread = dict.fromkeys(_SPREAD_KEYS, 0.0) | dict(self.param_spread or {})
        unknown = set(spread) - set(_SPREAD_KEYS)
        if unknown:
            raise ValueError(f"param_spread keys {sorted(unknown)} not in coef, mass, inertia")
        for k, v in spread.items():  # factors 1 +/- v: masses and inertias stay positive
            check_value(f"param_spread.{k}", v, "num", 0, 0.95)
        put("param_spread", spread)
        if self.reset_mode == "mixed":
            mix = dict(self.mixture or dict.fromkeys(MIXTURE_SOURCES, 1.0))
            unknown = sorted(set(mix) - set(MIXTURE_SOURCES))
            if unknown:
                raise ValueError(f"mixture keys {unknown} are not among {MIXTURE_SOURCES}")
            w = [float(mix.get(k, 0.0)) for k in MIXTURE_SOURCES]
            if any(not (v >= 0 and math.isfinite(v)) for v in w) or sum(w) <= 0:
                raise ValueError(f"mixture weights must be >= 0 with a positive sum, got {mix}")
            put("mixture_weights", tuple(w))

    @property
    def substeps(self) -> int:
        """Plant steps of ``dt`` per control period."""
        return round(self.control_period / self.dt)

    def periods(self, seconds: float) -> int:
        """Control periods needed to cover ``seconds`` (the first whole count reaching it)."""
        return math.ceil(seconds / self.control_period - 1e-6)


__all__ = [
    "COMPILE_MODES",
    "GROUND_MODES",
    "LIMITS",
    "MIXTURE_SOURCES",
    "OBS_NOISE_STD",
    "RESET_MODES",
    "EnvOptions",
]
