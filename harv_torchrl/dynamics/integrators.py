"""Fixed-step integrators and the plant step.

``rk4`` and ``euler`` are generic (``f(x) -> dx``); :func:`plant_step` applies one to the body
equations with the controls held over the step and renormalises the quaternion afterwards.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import torch

from . import quaternion as quat_
from .equations import state_derivative
from .params import HarvParams
from .state import QUAT

Method = Literal["rk4", "euler"]
METHODS: tuple[str, ...] = ("rk4", "euler")


def euler(f: Callable[[torch.Tensor], torch.Tensor], x: torch.Tensor, dt: float) -> torch.Tensor:
    """One explicit Euler step."""
    return x + dt * f(x)


def rk4(f: Callable[[torch.Tensor], torch.Tensor], x: torch.Tensor, dt: float) -> torch.Tensor:
    """One classical fourth-order Runge-Kutta step."""
    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


_INTEGRATORS = {"rk4": rk4, "euler": euler}


def plant_step(
    x: torch.Tensor,
    u: torch.Tensor,
    params: HarvParams,
    dt: float,
    *,
    method: Method = "rk4",
    rho: torch.Tensor | None = None,
) -> torch.Tensor:
    """Advance the body state ``(..., 13)`` by ``dt`` seconds with controls ``(..., 4)`` held."""
    try:
        integrate = _INTEGRATORS[method]
    except KeyError:
        raise ValueError(f"unknown integrator {method!r}; choose one of {METHODS}") from None
    x_next = integrate(lambda s: state_derivative(s, u, params, rho), x, dt)
    return torch.cat(
        (x_next[..., :6], quat_.normalize(x_next[..., QUAT]), x_next[..., 10:]),
        dim=-1,
    )


def integrate(
    x: torch.Tensor,
    u: torch.Tensor,
    params: HarvParams,
    dt: float,
    steps: int,
    *,
    method: Method = "rk4",
    rho: torch.Tensor | None = None,
    step: Callable[..., torch.Tensor] = plant_step,
) -> torch.Tensor:
    """``steps`` plant steps of ``dt`` from ``x`` with the controls ``u`` held: the batched
    open-loop flight (the pro-spin hold, the optimiser's knots, the env's control period with
    ideal actuators). ``step`` may be a compiled :func:`plant_step`."""
    kwargs = {"method": method} if rho is None else {"method": method, "rho": rho}
    for _ in range(int(steps)):
        x = step(x, u, params, dt, **kwargs)
    return x
