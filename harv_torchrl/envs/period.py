"""One control period of the batched plant (:func:`fly_period`), what
:class:`~.spin_env.HarvSpinEnv` integrates between two actions; the single-aircraft fast path
flies the same period on the compiled scalar plant
(:func:`harv_torchrl.dynamics.single.fly_period`, held to this one by the tests).

:func:`fly_period` integrates ``substeps`` plant steps with the commands held, the surfaces
following them ideally or through the rate-limited actuator, the throttle spooling with them
(``throttle=True``); with ideal actuators and constant thrust it is
:func:`~harv_torchrl.dynamics.integrate`, the same open-loop flight as the pro-spin hold.
"""

from __future__ import annotations

import torch

from ..dynamics import SPOOL_SECONDS, integrate, rate_limited
from ..dynamics.engine import throttle_thrust
from ..dynamics.state import H
from .options import EnvOptions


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
