"""Deterministic evaluation of a policy on the paper's seed spin (alpha_d = 0.3 rad).

The env is the training env's physics in mode ``spin`` with the noise-free handover (bank row 0,
no handover noise), the observation normalisation frozen at the training statistics, and the
policy's mode (TanhNormal) as the action.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import torch
from tensordict import TensorDictBase
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ..envs import HarvSpinEnv
from ..scenario import Trajectory

EVAL_TARGET_ALPHA: float = 0.3


def seed_eval_env(env_cfg: Mapping | None = None, *, seconds: float = 60.0,
                  device: str = "cpu", **overrides) -> HarvSpinEnv:
    """One aircraft, the seed handover, alpha_d = 0.3, ``seconds`` of flight."""
    from .builders import make_base_env

    # Training-only options are switched off: a staggered first episode would truncate the
    # evaluation at a random time; compiling the plant costs more than one evaluation saves (the
    # trainer, which evaluates its env every few iterations, passes compile_plant through).
    # The evaluation judges against the real ground whatever the training env did with it, and
    # flies the nominal aircraft: the training env's domain randomisation (parameter spread,
    # rate limits, sensor noise, delay) is off, as in ``harv evaluate``'s seed spin.
    kwargs = dict(reset_mode="spin", bank_size=1, bank_noise=0.0, handover_noise=0.0,
                  target_alpha=EVAL_TARGET_ALPHA, max_seconds=seconds, num_envs=1,
                  stagger_start=False, compile_plant=False, ground="terminate",
                  param_spread=None, actuator="ideal", obs_noise=0.0, action_delay=0)
    return make_base_env(env_cfg or {}, device=device, seed=0, **(kwargs | overrides))


def rollout(env: TransformedEnv | HarvSpinEnv,
            policy: Callable[[TensorDictBase], TensorDictBase]) -> TensorDictBase:
    """Deterministic rollout until the first aircraft is done (or ``max_seconds``); returns the
    stacked tensordict ``(N, T)``."""
    base = env.base_env if isinstance(env, TransformedEnv) else env
    steps = int(round(base.max_seconds / base.control_period)) + 1
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        return env.rollout(steps, policy, break_when_any_done=True)


def to_trajectory(td: TensorDictBase, *, handover: float = 30.0) -> Trajectory:
    """Convert the first aircraft of a rollout ``(N, T)`` to a :class:`Trajectory` whose time axis
    includes the hold (handover at ``handover`` s), for the twelve-panel figure."""
    from ..dynamics.state import OUTPUTS

    nxt = td["next"][0]
    first = td[0, :1]
    flight = torch.cat([torch.cat((first["flight", k], nxt["flight", k]), 0) for k in OUTPUTS],
                       -1)
    t = torch.cat((first["time"], nxt["time"]), 0).squeeze(-1) + handover
    surfaces = torch.cat((first["surfaces"], nxt["surfaces"]), 0)
    thrust = torch.cat((first["params", "thrust"], nxt["params", "thrust"]), 0).unsqueeze(-1)
    return Trajectory(t.double(), flight.double(), torch.cat((surfaces, thrust), -1).double(),
                      handover=handover)


def episode_metrics(td: TensorDictBase) -> dict[str, float]:
    """Recovery metrics of the first aircraft of a rollout (the env's own bookkeeping)."""
    nxt = td["next"][0]
    last = nxt[-1]
    alt = nxt["flight", "h"].squeeze(-1)
    rates = torch.stack([nxt["flight", k].squeeze(-1) for k in ("p", "q", "r")], -1)
    return {
        "recovered": bool(last["recovered"]),
        "time_to_recover_s": float(last["time_to_recover"]),
        "altitude_lost_ft": float(last["altitude_lost"]),
        "min_altitude_ft": float(alt.min()),
        "peak_rate_rad_s": float(rates.norm(dim=-1).max()),
        "final_alpha_err_rad": float(last["reward_terms", "alpha_err"]),
        "final_beta_rad": float(last["reward_terms", "beta_err"]),
        "final_mu_rad": float(last["reward_terms", "mu_err"]),
        "final_rate_rad_s": float(last["reward_terms", "rate_norm"]),
        "terminated": bool(last["terminated"]),
        "termination_reason": int(last["termination_reason"]),
        "flight_time_s": float(last["time"]),
    }
