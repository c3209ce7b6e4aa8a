"""What the model-based controllers read of the plant: the airframe of each aircraft and its
angular acceleration as a function of the surfaces.

The env carries the per-aircraft parameters under ``("params", ...)`` (mass, inertias, thrust,
``coef_scale``); :func:`plant_params` rebuilds the :class:`~harv_torchrl.dynamics.HarvParams`
the env integrates with, so a controller that "knows the model" knows each aircraft's own model
(the robustness study perturbs it; see :mod:`harv_torchrl.evaluation.scenarios`), while
:func:`nominal_params` is the design model a controller would really have.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import torch
from tensordict import TensorDictBase

from ..dynamics import HarvParams, default_params, state_derivative
from ..dynamics.state import RATES
from ..envs.aircraft import airframe


@lru_cache(maxsize=8)
def _base(dtype: torch.dtype, device: str) -> HarvParams:
    return default_params(dtype=dtype, device=device)


def nominal_params(x: torch.Tensor) -> HarvParams:
    """The nominal airframe in the dtype and device of ``x``."""
    return _base(x.dtype, str(x.device))


def plant_params(td: TensorDictBase) -> HarvParams:
    """The airframe of each aircraft of an env tensordict ``(N,)``."""
    x = td["plant_state"]
    return airframe(_base(x.dtype, str(x.device)), td.get("params", None))


def thrust(td: TensorDictBase) -> torch.Tensor:
    """Engine thrust ``(N, 1)`` lbf (idle when the tensordict does not say)."""
    x = td["plant_state"]
    if "params" in td.keys():
        return td["params", "thrust"].unsqueeze(-1).to(x.dtype)
    from ..dynamics import IDLE_THRUST_LBF

    return torch.full(x.shape[:-1] + (1,), IDLE_THRUST_LBF, dtype=x.dtype, device=x.device)


def _tiled(params: HarvParams, n: int, k: int) -> HarvParams:
    """``params`` of ``n`` aircraft for ``k`` copies of the batch stacked along dim 0 (fields
    with one value per aircraft are repeated; shared ones broadcast as they are)."""
    changes = {}
    for f in dataclasses.fields(params):
        v = getattr(params, f.name)
        if f.name in ("alpha_deg", "table") or not isinstance(v, torch.Tensor):
            continue
        if v.ndim > 0 and v.shape[0] == n and n > 1:
            changes[f.name] = v.repeat((k,) + (1,) * (v.ndim - 1))
    return dataclasses.replace(params, **changes) if changes else params


def rate_dynamics(
    x: torch.Tensor,
    surfaces: torch.Tensor,
    T: torch.Tensor,
    params: HarvParams,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Drift, control effectiveness and full state derivative at the current surfaces.

    Args: x ``(N, 13)`` body state; surfaces ``(N, 3)`` rad; T ``(N, 1)`` lbf.

    Returns:
        ``f`` ``(N, 3)``: omega_dot = d(p, q, r)/dt at ``surfaces`` (rad/s^2);
        ``G`` ``(N, 3, 3)``: d(omega_dot)/d(surfaces), rad/s^2 per rad, by forward-mode autograd
        in one ``jvp``: the batch is stacked three times, copy j with the unit tangent of
        surface j (aircraft are independent, so each row's tangent gives that row's Jacobian
        column). Three ``jvp`` calls on N rows gave the same numbers bit for bit at 2.7x the
        cost, at N = 1 and N = 1,024 alike (forward-mode's cost is per operation);
        ``xdot`` ``(N, 13)``: the body-state derivative at ``surfaces``.
    """
    n, m = surfaces.shape
    rows = (m, 1)
    xs, us, Ts = x.repeat(*rows), surfaces.repeat(*rows), T.repeat(*rows)
    tangent = torch.zeros_like(us)
    for j in range(m):
        tangent[j * n : (j + 1) * n, j] = 1.0
    tiled = _tiled(params, n, m)

    def omega_dot(u: torch.Tensor) -> torch.Tensor:
        return state_derivative(xs, torch.cat((u, Ts), -1), tiled)

    xdot, d = torch.func.jvp(omega_dot, (us,), (tangent,))
    G = d[:, RATES].reshape(m, n, -1).permute(1, 2, 0)
    return xdot[:n, RATES], G, xdot[:n]
