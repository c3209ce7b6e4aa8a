"""The task of one aircraft of :class:`~.spin_env.HarvSpinEnv`, written once: what a step does
around the plant's control period, and what the policy, the critic and the reward see of a
state. The batched env runs it on tensors (``xp=TORCH``), the single-aircraft fast path
(:mod:`.single`) on one aircraft's floats (``xp=SCALAR``, :mod:`harv_torchrl.xp`).

A step is :func:`command` (the clipped surface command, the one the plant flies, the throttle),
then the backend's control period (:func:`.period.fly_period` or the compiled scalar plant),
then :func:`step_tail` (the time grid, the termination, the failure and truncation flags, the
reward terms, the recovered latch, the clean observation: :func:`observe_state`), then
:func:`next_state`, the entries of the env's ``step(...)["next"]`` by name. A reset's state is
observed by :func:`observe` (the env's tensors only: resets stay with the env).
"""

from __future__ import annotations

from ..dynamics import flight_outputs
from ..dynamics.state import OBSERVED, OUTPUTS, RATES
from ..xp import TORCH
from . import terms as T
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


def command(opts: EnvOptions, action, state, lo, hi, *, xp=TORCH):
    """``(cmd, acting, thr_cmd, thr_acting)`` of ``action`` in ``state`` (before the step): the
    surface command clipped to ``[lo, hi]`` (the env's ``"applied_action"``), the one the plant
    flies (with ``action_delay`` the last step's, ``"pending_action"``), and likewise the
    throttle command (in [0, 1], NaN as 0; the setting kept without the ``throttle`` option)."""
    cmd = xp.maximum(xp.minimum(action[..., :3], hi), lo)
    acting = state["pending_action"] if opts.action_delay else cmd
    thr_cmd = state["throttle"]
    if opts.throttle:
        thr = xp.clip(xp.nan_to_zero(xp.unbind(action)[3]), 0.0, 1.0)
        thr_cmd = xp.expand_as(thr, thr_cmd)
    thr_acting = state["pending_throttle"] if opts.action_delay else thr_cmd
    return cmd, acting, thr_cmd, thr_acting


def observe_state(
    opts: EnvOptions,
    x,
    y,
    flight: dict,
    target,
    surfaces,
    action,
    prev_action,
    failure,
    latch: dict,
    t,
    h0,
    throttle,
    u_max,
    *,
    xp=TORCH,
) -> dict:
    """What a state shows, from its body state ``x``, its outputs ``y`` and ``flight`` (``y``
    by :data:`~harv_torchrl.dynamics.state.OUTPUTS` name): the reward terms, the latch after
    the sample at time ``t`` (from ``latch``, its entries before), the clean observation and
    the critic's ``privileged`` input, and the altitude loss: ``"altitude_loss"`` to now, and
    ``"altitude_loss_entry"`` to where the recovered condition that holds now began (to now
    outside it), the altitude lost that the latch records if the condition holds on."""
    terms = T.reward_terms(
        x[..., RATES],
        flight["alpha"],
        flight["beta"],
        flight["mu"],
        target,
        surfaces,
        action,
        prev_action,
        u_max,
        failure,
        sink_rate=-flight["V"] * xp.sin(flight["gamma"]),
        xp=xp,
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
        xp=xp,
    )
    h_entry = xp.where(new_latch["cond_time"] >= 0, new_latch["cond_start_h"], h)
    extra = (throttle,) if opts.throttle else ()
    clean = xp.concat((y[..., : len(OBSERVED)], target, *extra))
    return {
        "clean": clean,
        "privileged": xp.concat((clean, h, xp.as_float(new_latch["recovered"], h))),
        "flight": flight,
        "reward_terms": terms,
        "latch": new_latch,
        "altitude_loss": h0 - h,
        "altitude_loss_entry": h0 - h_entry,
    }


def step_tail(
    opts: EnvOptions,
    x,
    x0,
    time,
    time_limit,
    latch: dict,
    target,
    h0,
    surfaces,
    cmd,
    prev_action,
    throttle,
    u_max,
    *,
    xp=TORCH,
    outputs=flight_outputs,
) -> dict:
    """Everything a step does after the control period's flight (the env compiles it with the
    plant): a non-finite row keeps its last state ``x0``, time advances one period on the grid
    of whole periods, then the termination, the failure and truncation flags and
    :func:`observe_state` of the new state; ``latch`` is the state's before the step,
    ``outputs`` the plant outputs of a body state (the backend's)."""
    finite = xp.all_finite(x)
    x = xp.where(finite, x, x0)
    # Time is kept on the grid of whole control periods: float32 time summed step by step
    # drifts (20,000 steps of 0.01 s add up to 199.97 s), which shifted truncation.
    periods = xp.round(time / opts.control_period) + 1
    t = periods * opts.control_period
    y = outputs(x)
    flight = dict(zip(OUTPUTS, xp.columns(y)))
    reason = T.termination(flight["V"], flight["alpha"], flight["h"], finite, opts.envelope, xp=xp)
    terminated = T.is_failure(reason, latch["recovered"], opts.ground, xp=xp)
    obs = observe_state(
        opts, x, y, flight, target, surfaces, cmd, prev_action, terminated, latch, t, h0,
        throttle, u_max, xp=xp,
    )  # fmt: skip
    ended = (periods >= time_limit) | (reason != int(T.Termination.NONE))
    return {
        **obs,
        "plant_state": x,
        "time": t,
        "reason": reason,
        "terminated": terminated,
        "truncated": ended & xp.logical_not(terminated),
    }


def noise_draws(opts: EnvOptions, n: int, *, rng, dtype, device=None):
    """``(n, 8)`` standard normal draws from the env's generator ``rng`` for the observation
    noise of ``n`` aircraft, or ``None`` without ``obs_noise`` (nothing is drawn)."""
    if opts.obs_noise <= 0:
        return None
    import torch

    return torch.randn(n, len(OBSERVED), generator=rng, device=device, dtype=dtype)


def observation(opts: EnvOptions, clean, eps, obs_std, *, xp=TORCH):
    """The policy's ``"observation"``: the clean one with ``opts.obs_noise`` x ``obs_std`` x
    ``eps`` (standard normal draws, the env's generator) on the observed outputs."""
    if opts.obs_noise <= 0:
        return clean
    n = len(OBSERVED)
    return xp.concat((clean[..., :n] + opts.obs_noise * obs_std * eps, clean[..., n:]))


def observed(computed: dict, obs, action, reason) -> dict:
    """The entries :func:`observe_state`'s ``computed`` gives a state, by the env's key, with
    its (noisy) observation ``obs``, the applied ``action`` and the termination ``reason``."""
    return {
        "observation": obs,
        "privileged": computed["privileged"],
        "flight": computed["flight"],
        "reward_terms": computed["reward_terms"],
        "applied_action": action,
        **computed["latch"],
        "altitude_loss": computed["altitude_loss"],
        "altitude_loss_entry": computed["altitude_loss_entry"],
        "termination_reason": reason,
    }


def next_state(
    opts: EnvOptions, tail: dict, obs, *, surfaces, cmd, throttle, thr_cmd, xp=TORCH
) -> dict:
    """Every entry of a step's next state that the step writes (the env's ``step(...)["next"]``
    less the :data:`CARRIED` entries it does not touch), by key: :func:`step_tail`'s ``tail``,
    the observation ``obs``, and the base env's reward (``-failure_penalty`` on a failing step,
    the reward transforms add theirs)."""
    terminated, truncated = tail["terminated"], tail["truncated"]
    return {
        "plant_state": tail["plant_state"],
        "surfaces": surfaces,
        "prev_action": cmd,
        "pending_action": cmd,
        "time": tail["time"],
        "throttle": throttle,
        "pending_throttle": thr_cmd,
        **observed(tail, obs, cmd, tail["reason"]),
        "reward": -opts.failure_penalty * xp.as_float(terminated, tail["time"]),
        "done": terminated | truncated,
        "terminated": terminated,
        "truncated": truncated,
    }


def observe(opts: EnvOptions, state, action, reason, *, u_max, obs_std, rng=None):
    """Write into a fresh start ``state`` (a reset's tensordict, no failure) its outputs,
    reward terms, latch, observation (noisy with ``opts.obs_noise``, drawn from ``rng``) and
    ``privileged`` critic input; ``action`` the surfaces it starts with."""
    x = state["plant_state"]
    y = flight_outputs(x)
    computed = observe_state(
        opts,
        x,
        y,
        dict(zip(OUTPUTS, TORCH.columns(y))),
        state["target"],
        state["surfaces"],
        action,
        action,
        reason != int(T.Termination.NONE),
        {k: state[k] for k in LATCH_KEYS},
        state["time"],
        state["h_handover"],
        state["throttle"],
        u_max,
    )
    clean = computed["clean"]
    eps = noise_draws(opts, clean.shape[0], rng=rng, dtype=clean.dtype, device=clean.device)
    state.update(observed(computed, observation(opts, clean, eps, obs_std), action, reason))
    return state
