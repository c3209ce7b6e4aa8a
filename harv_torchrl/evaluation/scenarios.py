"""The evaluation scenarios: the paper's seed spin and the Monte-Carlo upsets.

- :func:`seed_env`: one aircraft, the noise-free seed handover (s0 at 15,000 ft, 30 s pro-spin
  hold), alpha_d = 0.3 rad, ideal actuators, nominal airframe.
- :data:`EVAL_UPSETS`: the Monte-Carlo distribution of upset initial conditions. It is
  **disjoint from the training distribution** (:class:`UpsetDistribution` defaults, altitude
  9,000-20,000 ft): every evaluation upset starts *above* 20,000 ft (20,000-25,000 ft), where
  the air is 20-35 % thinner than in training, so the same rates come with less aerodynamic damping
  and control power. It is also wider in the rotation it starts with (yaw rate +/-2.5 rad/s vs
  +/-2.0, roll rate +/-2.0 vs +/-1.5, alpha down to 25 deg), so part of it is a region no training
  state covered in any coordinate. Heading 0, at the origin; alpha_d = 0.3 rad for every aircraft.
- :func:`monte_carlo_env`: N aircraft from :data:`EVAL_UPSETS` in one batched env; with
  ``robust=True`` each aircraft's aerodynamic derivatives (all 33 columns independently), mass
  and inertia are scaled by factors uniform in [0.8, 1.2] (:data:`ROBUST_SPREAD`) and the surfaces
  follow the rate-limited actuator (HARV rates: 40, 100, 82 deg/s).
"""

from __future__ import annotations

from ..dynamics import DEG
from ..envs import HarvSpinEnv
from ..envs.initial_conditions import UpsetDistribution
from ..training.evaluation import EVAL_TARGET_ALPHA, seed_eval_env

EVAL_UPSETS = UpsetDistribution(
    V=(150.0, 450.0), alpha=(25.0 * DEG, 88.0 * DEG), beta=(-20.0 * DEG, 20.0 * DEG),
    p=(-2.0, 2.0), q=(-0.5, 0.5), r=(-2.5, 2.5), mu=(-180.0 * DEG, 180.0 * DEG),
    gamma=(-90.0 * DEG, 0.0), h=(20_000.0, 25_000.0),
)

#: Relative half-widths of the robustness study's per-aircraft perturbations.
ROBUST_SPREAD: dict[str, float] = {"coef": 0.2, "mass": 0.2, "inertia": 0.2}


def disjoint_from_training(dist: UpsetDistribution = EVAL_UPSETS,
                           train: UpsetDistribution = UpsetDistribution()) -> bool:
    """True when the two boxes share no interior point (some coordinate's ranges are apart)."""
    a, b = dist.bounds(), train.bounds()
    return bool(((a[:, 0] >= b[:, 1]) | (a[:, 1] <= b[:, 0])).any())


#: Control period of controllers that do not declare one (s); a controller's own
#: ``control_period`` attribute (e.g. the RL policy's training rate) takes precedence.
DEFAULT_CONTROL_PERIOD: float = 0.05


def control_period_of(controller) -> float:
    """The period (s) at which ``controller`` is meant to act."""
    return float(getattr(controller, "control_period", None) or DEFAULT_CONTROL_PERIOD)


def seed_env(*, seconds: float = 90.0, actuator: str = "ideal",
             control_period: float = DEFAULT_CONTROL_PERIOD) -> HarvSpinEnv:
    """One aircraft at the noise-free seed handover, alpha_d = 0.3 rad, ``seconds`` of flight
    (the same env as the trainer's periodic evaluation, :func:`seed_eval_env`)."""
    return seed_eval_env(seconds=seconds, actuator=actuator, control_period=control_period)


def monte_carlo_env(n: int, *, seed: int = 0, seconds: float = 90.0, robust: bool = False,
                    upsets: UpsetDistribution = EVAL_UPSETS,
                    control_period: float = DEFAULT_CONTROL_PERIOD) -> HarvSpinEnv:
    """``n`` aircraft drawn from ``upsets`` with generator seed ``seed`` (same seed, same upsets,
    same perturbations: every controller meets the same aircraft)."""
    if n < 1:
        raise ValueError(f"--monte-carlo must be >= 1 aircraft, got {n}")
    return HarvSpinEnv(num_envs=n, reset_mode="upset", upsets=upsets,
                       target_alpha=EVAL_TARGET_ALPHA, max_seconds=seconds,
                       param_spread=ROBUST_SPREAD if robust else None,
                       actuator="rate_limited" if robust else "ideal", seed=seed,
                       control_period=control_period)
