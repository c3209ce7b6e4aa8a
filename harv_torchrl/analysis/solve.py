"""Levenberg-Marquardt on exact (autograd) Jacobians, for trim and equilibrium problems."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch


class TrimError(ValueError):
    """A trim or equilibrium problem that is ill-posed or did not converge."""


@dataclass(frozen=True)
class Solution:
    z: torch.Tensor  # unknowns at the solution, physical units
    residual: float  # max |f(z)| at the solution
    iterations: int


def levenberg_marquardt(
    f: Callable[[torch.Tensor], torch.Tensor],
    z0: torch.Tensor,
    *,
    scale: torch.Tensor | None = None,
    tol: float = 1e-11,
    max_iter: int = 200,
    what: str = "trim",
) -> Solution:
    """Solve ``f(z) = 0`` from ``z0`` (float64 recommended).

    The unknowns are scaled by ``scale`` (typical magnitudes) so that a step is measured in
    comparable units; the Jacobian is ``torch.func.jacfwd`` of ``f``, exact to round-off.
    Raises :class:`TrimError` naming ``what`` and the final residual if it does not converge.
    """
    scale = torch.ones_like(z0) if scale is None else scale
    g = lambda s: f(s * scale)  # noqa: E731
    jac = torch.func.jacfwd(g)
    s = (z0 / scale).detach().clone()
    r = g(s)
    cost = float(r.square().sum())
    lam = 1e-3
    for it in range(1, max_iter + 1):
        if not torch.isfinite(r).all():
            raise TrimError(f"{what}: the residual became non-finite at iteration {it}")
        if float(r.abs().max()) < tol:
            return Solution(s * scale, float(r.abs().max()), it - 1)
        J = jac(s)
        JtJ = J.T @ J
        Jtr = J.T @ r
        while True:
            damp = lam * torch.diag(torch.diag(JtJ).clamp_min(1e-12))
            step = torch.linalg.solve(JtJ + damp, -Jtr)
            s_try = s + step
            r_try = g(s_try)
            cost_try = float(r_try.square().sum())
            if torch.isfinite(r_try).all() and cost_try < cost:
                s, r, cost = s_try, r_try, cost_try
                lam = max(lam / 10.0, 1e-12)
                break
            lam *= 10.0
            if lam > 1e12:
                raise TrimError(
                    f"{what} did not converge: stalled at residual {float(r.abs().max()):.3e} "
                    f"after {it} iterations (try another initial guess)"
                )
    raise TrimError(
        f"{what} did not converge in {max_iter} iterations: residual "
        f"{float(r.abs().max()):.3e} > {tol:g}"
    )
