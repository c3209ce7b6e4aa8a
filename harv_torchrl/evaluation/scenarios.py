"""The evaluation scenarios: the paper's seed spin, held-out departures and developed spins, the
Monte-Carlo box upsets, and any user file of initial states.

Named scenarios (``harv evaluate --scenario seed,departures,spins,box``), each drawn with a seed
and ranges that training never uses:

- ``seed``: the paper's seed spin (one aircraft, figures and the per-controller table).
- ``departures``: :data:`EVAL_DEPARTURES`, departures flown into by the plant
  (:mod:`harv_torchrl.envs.departures`) from a *wider* entry box than training's (airspeed
  180-650 vs 200-600 ft/s, altitude 10,000-32,000 vs 12,000-30,000 ft, hold 2-12 vs 2-10 s,
  aft stick -25..-12 vs -25..-15 deg) and drawn with generator seed ``DEPARTURE_SEED + seed``
  (training's bank uses seed 0 and the default distribution).
- ``spins``: developed spins, :data:`~harv_torchrl.envs.departures.SPINS` (a 15-30 s full
  pro-spin hold from a spin entry; only |omega| >= 1 rad/s at handover kept), generator seed
  ``SPIN_SEED + seed``. Training never draws from this distribution at all.
- ``box``: :data:`EVAL_UPSETS` below (the earlier Monte-Carlo; about half of it leaves the data
  before any controller can act, so it measures the box more than the controllers).

``--initial-states FILE`` flies a user's own set
(:func:`~harv_torchrl.evaluation.initial_states.load_initial_states`).

- :func:`seed_env`: one aircraft, the noise-free seed handover (s0 at 15,000 ft, 30 s pro-spin
  hold), alpha_d = 0.3 rad, ideal actuators, nominal airframe.
- :data:`EVAL_UPSETS`: the Monte-Carlo distribution of upset initial conditions. It is
  **disjoint from the training distribution** (:class:`UpsetDistribution` defaults, altitude
  9,000-20,000 ft): every evaluation upset starts *above* 20,000 ft (20,000-25,000 ft), where
  the air is 20-35 % thinner than in training, so the same rates come with less aerodynamic damping
  and control power. It is also wider in the rotation it starts with (yaw rate +/-2.5 rad/s vs
  +/-2.0, roll rate +/-2.0 vs +/-1.5, alpha down to 25 deg), so part of it is a region no training
  state covered in any coordinate. Heading 0, at the origin; alpha_d = 0.3 rad for every aircraft.
- :func:`scenario_states` draws a batch scenario's states; :func:`states_env` flies them in one
  batched env; with ``robust=True`` each aircraft's aerodynamic derivatives (all 33 columns
  independently), mass and inertia are scaled by factors uniform in [0.8, 1.2]
  (:data:`ROBUST_SPREAD`) and the surfaces follow the rate-limited actuator (HARV rates: 40,
  100, 82 deg/s).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path

import torch

from ..dynamics import DEG
from ..envs import HarvSpinEnv
from ..envs.config import env_from_config
from ..envs.departures import SPINS, DepartureDistribution, departure_bank
from ..envs.initial_conditions import UpsetDistribution
from ..envs.seed import EVAL_TARGET_ALPHA
from .initial_states import STATE_COLUMNS, load_initial_states, save_initial_states

#: Held-out departures: a wider entry box than training's DepartureDistribution() defaults.
EVAL_DEPARTURES = dataclasses.replace(
    DepartureDistribution(),
    V=(180.0, 650.0),
    h=(10_000.0, 32_000.0),
    hold=(2.0, 12.0),
    de_deg=(-25.0, -12.0),
)
#: Generator seeds of the held-out sets (``+ --seed``); training's departure bank uses seed 0.
DEPARTURE_SEED: int = 1_000_003
SPIN_SEED: int = 2_000_003
#: Named batch scenarios of ``harv evaluate --scenario`` (``seed`` is the single seed spin).
SCENARIOS: tuple[str, ...] = ("seed", "departures", "spins", "box")

EVAL_UPSETS = UpsetDistribution(
    V=(150.0, 450.0),
    alpha=(25.0 * DEG, 88.0 * DEG),
    beta=(-20.0 * DEG, 20.0 * DEG),
    p=(-2.0, 2.0),
    q=(-0.5, 0.5),
    r=(-2.5, 2.5),
    mu=(-180.0 * DEG, 180.0 * DEG),
    gamma=(-90.0 * DEG, 0.0),
    h=(20_000.0, 25_000.0),
)

#: Relative half-widths of the robustness study's per-aircraft perturbations.
ROBUST_SPREAD: dict[str, float] = {"coef": 0.2, "mass": 0.2, "inertia": 0.2}


def disjoint_from_training(
    dist: UpsetDistribution = EVAL_UPSETS, train: UpsetDistribution = UpsetDistribution()
) -> bool:
    """True when the two boxes share no interior point (some coordinate's ranges are apart)."""
    a, b = dist.bounds(), train.bounds()
    return bool(((a[:, 0] >= b[:, 1]) | (a[:, 1] <= b[:, 0])).any())


#: Control period of controllers that do not declare one (s); a controller's own
#: ``control_period`` attribute (e.g. the RL policy's training rate) takes precedence.
DEFAULT_CONTROL_PERIOD: float = 0.05


def control_period_of(controller) -> float:
    """The period (s) at which ``controller`` is meant to act."""
    return float(getattr(controller, "control_period", None) or DEFAULT_CONTROL_PERIOD)


def seed_env(
    env_cfg: Mapping | None = None, *, seconds: float = 90.0, device: str = "cpu", **overrides
) -> HarvSpinEnv:
    """One aircraft at the noise-free seed handover, alpha_d = 0.3 rad, ``seconds`` of flight,
    the ground a failure, the nominal airframe with ideal actuators: ``harv evaluate``'s seed
    spin and the trainer's periodic evaluation (which passes its ``cfg.env``, as a plain dict,
    for the options a policy needs: control period, throttle, thrust).

    The training env's other options are switched off: a staggered first episode would
    truncate the flight at a random time; compiling the plant costs more than one evaluation
    saves (``overrides`` may turn it on); and its domain randomisation (parameter spread, rate
    limits, sensor noise, delay) is off. ``overrides`` (e.g. ``actuator``, ``control_period``,
    ``throttle``) go to the env last; the control period defaults to
    :data:`DEFAULT_CONTROL_PERIOD` when neither gives one."""
    kwargs = dict(
        reset_mode="spin",
        bank_size=1,
        bank_noise=0.0,
        handover_noise=0.0,
        target_alpha=EVAL_TARGET_ALPHA,
        max_seconds=seconds,
        num_envs=1,
        stagger_start=False,
        compile_plant=False,
        ground="terminate",
        param_spread=None,
        actuator="ideal",
        obs_noise=0.0,
        action_delay=0,
    )
    if "control_period" not in dict(env_cfg or {}):
        kwargs["control_period"] = DEFAULT_CONTROL_PERIOD
    return env_from_config(env_cfg, device=device, seed=0, **(kwargs | overrides))


def throttle_of(controller) -> bool:
    """Whether ``controller`` commands the throttle (a policy trained with ``env.throttle``)."""
    return bool(getattr(controller, "throttle", False))


def scenario_states(name: str, n: int, *, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """``n`` body states ``(n, 13)`` float64 of a named batch scenario and the surfaces each
    starts with ``(n, 3)`` (the held departure input; zeros for ``box``)."""
    if name == "departures":
        x, u = departure_bank(n, EVAL_DEPARTURES, seed=DEPARTURE_SEED + seed, dtype=torch.float64)
        return x, u[:, :3]
    if name == "spins":
        x, u = departure_bank(n, SPINS, seed=SPIN_SEED + seed, dtype=torch.float64)
        return x, u[:, :3]
    if name == "box":
        from ..envs.initial_conditions import sample_upsets

        gen = torch.Generator().manual_seed(seed)
        return sample_upsets(n, gen, EVAL_UPSETS, dtype=torch.float64), torch.zeros(
            n, 3, dtype=torch.float64
        )
    raise ValueError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS[1:])}")


def states_env(
    states: torch.Tensor,
    surfaces: torch.Tensor | None = None,
    *,
    seconds: float = 90.0,
    robust: bool = False,
    control_period: float = DEFAULT_CONTROL_PERIOD,
    seed: int = 0,
    compile_plant: bool | str = False,
    throttle: bool = False,
    **options,
) -> HarvSpinEnv:
    """One aircraft per row of ``states`` (body, ``(n, 13)``), alpha_d = 0.3 rad, the ground
    a failure; ``robust`` adds :data:`ROBUST_SPREAD` and rate-limited surfaces (and engine
    spool-up with ``throttle``). ``options``: other env options, or these replaced (e.g.
    ``param_spread``, ``actuator``, ``action_delay``)."""
    kw = {
        "param_spread": ROBUST_SPREAD if robust else None,
        "actuator": "rate_limited" if robust else "ideal",
        **options,
    }
    return HarvSpinEnv(
        num_envs=states.shape[0],
        reset_mode="states",
        initial_states=states,
        initial_surfaces=surfaces,
        target_alpha=EVAL_TARGET_ALPHA,
        max_seconds=seconds,
        seed=seed,
        control_period=control_period,
        compile_plant=compile_plant,
        throttle=throttle,
        **kw,
    )


@dataclasses.dataclass
class Aircraft:
    """The aircraft to bound: body ``states`` ``(n, 13)`` float32 (as flown), initial ``surfaces``
    ``(n, 3)``, the env factory, and ``name`` (scenario)."""

    name: str
    states: torch.Tensor
    surfaces: torch.Tensor | None

    def env(self, rows: torch.Tensor | None = None, *, seconds: float, period: float):
        """A nominal evaluation env of these aircraft (``rows`` of them, repeats allowed)."""
        idx = torch.arange(self.states.shape[0]) if rows is None else rows
        surf = None if self.surfaces is None else self.surfaces[idx]
        return states_env(self.states[idx], surf, seconds=seconds, control_period=period)


def seed_aircraft() -> Aircraft:
    """The seed spin's handover, exactly as ``harv evaluate`` flies it."""
    td = seed_env(seconds=1.0).reset()
    return Aircraft("seed", td["plant_state"].clone(), td["surfaces"].clone())


def scenario_aircraft(
    scenario: str | None, n: int, *, seed: int = 0, initial_states: str | Path | None = None
) -> Aircraft:
    """The aircraft of a named scenario (``seed`` or a batch one) or of a states file."""
    if initial_states is not None:
        return Aircraft("states", load_initial_states(initial_states).float(), None)
    if scenario == "seed":
        return seed_aircraft()
    states, surfaces = scenario_states(scenario, n, seed=seed)
    return Aircraft(scenario, states.float(), surfaces.float())


__all__ = [
    "DEFAULT_CONTROL_PERIOD",
    "DEPARTURE_SEED",
    "EVAL_DEPARTURES",
    "EVAL_TARGET_ALPHA",
    "EVAL_UPSETS",
    "ROBUST_SPREAD",
    "SCENARIOS",
    "SPINS",
    "SPIN_SEED",
    "STATE_COLUMNS",
    "Aircraft",
    "control_period_of",
    "disjoint_from_training",
    "load_initial_states",
    "save_initial_states",
    "scenario_aircraft",
    "scenario_states",
    "seed_aircraft",
    "seed_env",
    "states_env",
    "throttle_of",
]
