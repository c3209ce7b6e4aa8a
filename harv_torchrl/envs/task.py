"""The task of :class:`~.spin_env.HarvSpinEnv` as pure functions: its TorchRL specs, one
control period of flight (:func:`fly_period`) and what the policy, the critic and the reward
see of a state (:func:`observe`); the class around them is plumbing.

:func:`fly_period` integrates ``substeps`` plant steps with the commands held, the surfaces
following them ideally or through the rate-limited actuator, the throttle spooling with them
(``throttle=True``); with ideal actuators and constant thrust it is
:func:`~harv_torchrl.dynamics.integrate`, the same open-loop flight as the pro-spin hold.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded

from ..dynamics import SPOOL_SECONDS, flight_outputs, integrate, rate_limited
from ..dynamics.engine import throttle_thrust
from ..dynamics.params import column_names
from ..dynamics.state import OBSERVED, OUTPUTS, RATES, H, observation_layout, privileged_layout
from . import terms as T
from .aircraft import PARAM_KEYS
from .latch import update_latch
from .options import EnvOptions

#: Keys a step carries over unchanged (or updates through the latch) from the last state.
CARRIED: tuple[str, ...] = (
    "target",
    "h_handover",
    "cond_time",
    "cond_start_t",
    "cond_start_h",
    "time_to_recover",
    "altitude_lost",
    "recovered",
    "time_limit",
    "params",
)
#: Per-aircraft scalars the env carries in its tensordict.
SCALAR_KEYS: tuple[str, ...] = (
    "throttle",
    "pending_throttle",
    "time",
    "h_handover",
    "cond_time",
    "cond_start_t",
    "cond_start_h",
    "altitude_loss",
    "time_to_recover",
    "altitude_lost",
    "time_limit",
)


def env_specs(N: int, dtype, device, throttle: bool, lo, hi) -> dict:
    """``observation_spec``, ``action_spec`` (the surface bounds ``lo``, ``hi``, and the
    throttle in [0, 1] with ``throttle``), ``reward_spec`` and ``done_spec`` of N aircraft."""

    def vec(n):
        return Unbounded(shape=(N, n), dtype=dtype, device=device)

    scalar, flag = vec(1), Categorical(2, shape=(N, 1), dtype=torch.bool, device=device)
    n_coef = len(column_names())
    params = {
        k: Unbounded(shape=(N, n_coef) if k == "coef_scale" else (N,), dtype=dtype, device=device)
        for k in PARAM_KEYS
    }
    observation = Composite(
        observation=vec(len(observation_layout(throttle))),
        privileged=vec(len(privileged_layout(throttle))),
        flight=Composite({k: scalar.clone() for k in OUTPUTS}, shape=(N,)),
        reward_terms=Composite({k: scalar.clone() for k in T.TERM_NAMES}, shape=(N,)),
        plant_state=vec(13),
        target=vec(3),
        recovered=flag.clone(),
        **{k: vec(3) for k in ("surfaces", "prev_action", "applied_action", "pending_action")},
        **{k: scalar.clone() for k in SCALAR_KEYS},
        termination_reason=Categorical(
            len(T.Termination), shape=(N, 1), dtype=torch.int64, device=device
        ),
        params=Composite(params, shape=(N,)),
        shape=(N,),
    )
    if throttle:
        lo, hi = torch.cat((lo, lo.new_zeros(1))), torch.cat((hi, hi.new_ones(1)))
    n = lo.shape[-1]
    return {
        "observation_spec": observation,
        "action_spec": Bounded(
            low=lo.expand(N, n), high=hi.expand(N, n), shape=(N, n), dtype=dtype, device=device
        ),
        "reward_spec": Unbounded(shape=(N, 1), dtype=dtype, device=device),
        "done_spec": Composite(
            done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=(N,)
        ),
    }


def fly_period(
    step, opts: EnvOptions, x, surfaces, throttle, acting, thr_acting, params, idle, *, rate, lo, hi
):
    """One control period: ``(x, surfaces, throttle)`` after ``opts.substeps`` plant steps
    ``step`` (:func:`~harv_torchrl.dynamics.plant_step` or a compiled one) of ``opts.dt``, with
    the surface command ``acting`` and the throttle command ``thr_acting`` held; ``idle``
    ``(N, 1)`` lbf."""
    dt, method = opts.dt, opts.integrator
    if opts.actuator == "ideal" and not opts.throttle:
        u = torch.cat((acting, idle), -1)
        return (
            integrate(x, u, params, dt, opts.substeps, method=method, step=step),
            acting,
            throttle,
        )
    spool = dt / SPOOL_SECONDS
    for _ in range(opts.substeps):
        if opts.actuator == "ideal":
            surfaces = acting
        else:
            surfaces = rate_limited(surfaces, acting, rate, dt, lo, hi)
        thrust = idle
        if opts.throttle:
            throttle = (
                thr_acting
                if opts.actuator == "ideal"
                else throttle + (thr_acting - throttle).clamp(-spool, spool)
            )
            thrust = throttle_thrust(x[:, H : H + 1], idle, throttle, opts.max_thrust)
        x = step(x, torch.cat((surfaces, thrust), -1), params, dt, method=method)
    return x, surfaces, throttle


def observe(
    opts: EnvOptions,
    state: TensorDictBase,
    action: torch.Tensor,
    prev_action: torch.Tensor,
    reason: torch.Tensor,
    y: torch.Tensor | None = None,
    failure: torch.Tensor | None = None,
    *,
    u_max: torch.Tensor,
    obs_std: torch.Tensor,
    rng: torch.Generator | None = None,
) -> TensorDictBase:
    """Write into ``state`` (a post-step state) its outputs, reward terms, recovered latch
    (:mod:`.latch`), ``observation`` (noisy with ``opts.obs_noise``, drawn from ``rng``) and
    ``privileged`` critic input; ``y`` its ``flight_outputs`` if known, ``failure`` whether the
    step failed (default: any termination reason); ``u_max`` the surface travel the action terms
    are scaled by, ``obs_std`` the noise's standard deviations (``OBS_NOISE_STD``)."""
    x = state["plant_state"]
    y = flight_outputs(x) if y is None else y
    flight = {k: y[:, i : i + 1] for i, k in enumerate(OUTPUTS)}
    target = state["target"]
    if failure is None:
        failure = reason != int(T.Termination.NONE)
    terms = T.reward_terms(
        x[:, RATES],
        flight["alpha"],
        flight["beta"],
        flight["mu"],
        target,
        state["surfaces"],
        action,
        prev_action,
        u_max,
        failure,
        sink_rate=-flight["V"] * torch.sin(flight["gamma"]),
    )
    h, h0 = flight["h"], state["h_handover"]
    latch = update_latch(
        state,
        T.in_recovered_condition(terms, opts.recovery),
        state["time"],
        h,
        h0,
        period=opts.control_period,
        hold_periods=opts.periods(opts.recovery.hold_s),
    )
    extra = (state["throttle"],) if opts.throttle else ()
    n = len(OBSERVED)
    clean = torch.cat((y[:, :n], target, *extra), -1)
    obs = clean
    if opts.obs_noise > 0:
        eps = torch.randn(y.shape[0], n, generator=rng, device=y.device, dtype=y.dtype)
        obs = torch.cat((y[:, :n] + opts.obs_noise * obs_std * eps, target, *extra), -1)
    state.update(
        {
            "observation": obs,
            "privileged": torch.cat((clean, h, latch["recovered"].to(h.dtype)), -1),
            "flight": flight,
            "reward_terms": terms,
            "applied_action": action,
            **latch,
            "altitude_loss": h0 - h,
            "termination_reason": reason,
        }
    )
    return state
