"""What the model-based controllers read of the plant: the airframe of each aircraft and its
angular acceleration as a function of the surfaces.

The env carries the per-aircraft parameters under ``("params", ...)`` (mass, inertias, thrust,
``coef_scale``); :func:`plant_params` rebuilds the :class:`~harv_torchrl.dynamics.HarvParams`
the env integrates with, so a controller that "knows the model" knows each aircraft's own model
(the robustness study perturbs it; see :mod:`harv_torchrl.evaluation.scenarios`), while
:func:`nominal_params` is the design model a controller would really have.
"""

from __future__ import annotations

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
        (one ``jvp`` per surface; aircraft are independent, so a tangent that is the same unit
        vector for every row gives every row's Jacobian column at once);
        ``xdot`` ``(N, 13)``: the body-state derivative at ``surfaces``.
    """

    def omega_dot(u: torch.Tensor) -> torch.Tensor:
        return state_derivative(x, torch.cat((u, T), -1), params)

    cols = []
    xdot = None
    for j in range(3):
        tangent = torch.zeros_like(surfaces)
        tangent[:, j] = 1.0
        xdot, dcol = torch.func.jvp(omega_dot, (surfaces,), (tangent,))
        cols.append(dcol[:, RATES])
    G = torch.stack(cols, -1)
    return xdot[:, RATES], G, xdot
