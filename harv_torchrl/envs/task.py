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
from ..dynamics.state import (
    OBSERVED,
    OUT,
    OUTPUTS,
    RATES,
    H,
    observation_layout,
    privileged_layout,
)
from . import terms as T
from .aircraft import PARAM_KEYS
from .latch import LATCH_KEYS, update_latch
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


def observe_tensors(
    opts: EnvOptions,
    x: torch.Tensor,
    y: torch.Tensor,
    target: torch.Tensor,
    surfaces: torch.Tensor,
    action: torch.Tensor,
    prev_action: torch.Tensor,
    failure: torch.Tensor,
    latch: dict,
    t: torch.Tensor,
    h0: torch.Tensor,
    throttle: torch.Tensor,
    u_max: torch.Tensor,
) -> dict:
    """What :func:`observe` computes, on tensors: the flight outputs by name, the reward terms,
    the latch after the sample at time ``t`` (from ``latch``, its entries before), the clean
    observation and the critic's ``privileged`` input, and the altitude loss; ``y`` the outputs
    of the body state ``x``."""
    flight = {k: y[:, i : i + 1] for i, k in enumerate(OUTPUTS)}
    terms = T.reward_terms(
        x[:, RATES],
        flight["alpha"],
        flight["beta"],
        flight["mu"],
        target,
        surfaces,
        action,
        prev_action,
        u_max,
        failure,
        sink_rate=-flight["V"] * torch.sin(flight["gamma"]),
    )
    h = flight["h"]
    new_latch = update_latch(
        latch,
        T.in_recovered_condition(terms, opts.recovery),
        t,
        h,
        h0,
        period=opts.control_period,
        hold_periods=opts.periods(opts.recovery.hold_s),
    )
    extra = (throttle,) if opts.throttle else ()
    clean = torch.cat((y[:, : len(OBSERVED)], target, *extra), -1)
    return {
        "clean": clean,
        "privileged": torch.cat((clean, h, new_latch["recovered"].to(h.dtype)), -1),
        "flight": flight,
        "reward_terms": terms,
        "latch": new_latch,
        "altitude_loss": h0 - h,
    }


def step_tail(
    opts: EnvOptions,
    x: torch.Tensor,
    x0: torch.Tensor,
    time: torch.Tensor,
    time_limit: torch.Tensor,
    latch: dict,
    target: torch.Tensor,
    h0: torch.Tensor,
    surfaces: torch.Tensor,
    cmd: torch.Tensor,
    prev_action: torch.Tensor,
    throttle: torch.Tensor,
    u_max: torch.Tensor,
) -> dict:
    """Everything a step does after the control period's flight, on tensors (the env compiles
    it with the plant): a non-finite row keeps its last state ``x0``, time advances one period
    on the grid of whole periods, then the termination, the failure and truncation flags and
    :func:`observe_tensors` of the new state; ``latch`` is the state's before the step."""
    finite = torch.isfinite(x).all(-1, keepdim=True)
    x = torch.where(finite, x, x0)
    # Time is kept on the grid of whole control periods: float32 time summed step by step
    # drifts (20,000 steps of 0.01 s add up to 199.97 s), which shifted truncation.
    periods = torch.round(time / opts.control_period) + 1
    t = periods * opts.control_period
    y = flight_outputs(x)
    V, alpha, h = (y[:, OUT[k] : OUT[k] + 1] for k in ("V", "alpha", "h"))
    reason = T.termination(V, alpha, h, finite, opts.envelope)
    terminated = T.is_failure(reason, latch["recovered"], opts.ground)
    obs = observe_tensors(
        opts, x, y, target, surfaces, cmd, prev_action, terminated, latch, t, h0, throttle, u_max
    )
    truncated = ((periods >= time_limit) | (reason != int(T.Termination.NONE))) & ~terminated
    return {
        **obs,
        "plant_state": x,
        "time": t,
        "reason": reason,
        "terminated": terminated,
        "truncated": truncated,
    }


def observe(
    opts: EnvOptions,
    state: TensorDictBase,
    action: torch.Tensor,
    prev_action: torch.Tensor,
    reason: torch.Tensor,
    *,
    u_max: torch.Tensor,
    obs_std: torch.Tensor,
    rng: torch.Generator | None = None,
    computed: dict | None = None,
) -> TensorDictBase:
    """Write into ``state`` (a post-step state) its outputs, reward terms, recovered latch
    (:mod:`.latch`), ``observation`` (noisy with ``opts.obs_noise``, drawn from ``rng``) and
    ``privileged`` critic input; ``computed`` is :func:`observe_tensors` of it if known (a
    step's :func:`step_tail`), else the state is a fresh start (no failure) and it is computed
    here. ``u_max`` the surface travel the action terms are scaled by, ``obs_std`` the noise's
    standard deviations (``OBS_NOISE_STD``)."""
    if computed is None:
        x = state["plant_state"]
        latch = {k: state[k] for k in LATCH_KEYS}
        computed = observe_tensors(
            opts,
            x,
            flight_outputs(x),
            state["target"],
            state["surfaces"],
            action,
            prev_action,
            reason != int(T.Termination.NONE),
            latch,
            state["time"],
            state["h_handover"],
            state["throttle"],
            u_max,
        )
    obs = computed["clean"]
    if opts.obs_noise > 0:
        n, y = len(OBSERVED), obs
        eps = torch.randn(y.shape[0], n, generator=rng, device=y.device, dtype=y.dtype)
        obs = torch.cat((y[:, :n] + opts.obs_noise * obs_std * eps, y[:, n:]), -1)
    state.update(
        {
            "observation": obs,
            "privileged": computed["privileged"],
            "flight": computed["flight"],
            "reward_terms": computed["reward_terms"],
            "applied_action": action,
            **computed["latch"],
            "altitude_loss": computed["altitude_loss"],
            "termination_reason": reason,
        }
    )
    return state
