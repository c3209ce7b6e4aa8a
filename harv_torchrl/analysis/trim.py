"""Trim and equilibria of the paper's eight states at a fixed altitude, and linearization.

The unknowns and residuals live in the wind-axis form
(:func:`~harv_torchrl.dynamics.wind_axis_derivatives`) restricted to
x8 = [V, alpha, beta, p, q, r, mu, gamma]; chi and h do not enter x8's derivatives at a fixed
altitude (air density frozen at ``altitude``). All computations are float64.

- :func:`trim_level` -- wings-level, straight, level flight at a speed: solves alpha, stabilator and
  thrust.
- :func:`spin_equilibrium` -- all eight states for fixed surfaces and thrust, from a guess (default
  the paper's s0): a steady spin is an equilibrium of x8 while chi turns at a constant rate.
- :func:`linearize` -- (A, B) = d(x8_dot)/d(x8, u) at any point; eigenvalues, mode summary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from ..dynamics import (
    DEG,
    IDLE_THRUST_LBF,
    body_to_wind,
    default_params,
    plant_step,
    wind_axis_derivatives,
    wind_to_body,
)
from ..dynamics.atmosphere import check_altitude, density
from ..dynamics.state import PAPER_STATE
from ..envs.seed import SEED_S0
from .modes import Mode, mode_summary
from .solve import TrimError, levenberg_marquardt

_F64 = torch.float64


@dataclass
class TrimResult:
    """A trimmed point: eight states, four controls, residual, and the linear model there."""

    state: dict[str, float]
    controls: dict[str, float]
    altitude: float
    residual: float
    iterations: int
    A: torch.Tensor = field(repr=False)
    B: torch.Tensor = field(repr=False)
    eigenvalues: torch.Tensor = field(repr=False)
    modes: list[Mode] = field(repr=False)

    def to_json(self) -> dict:
        """JSON-ready dict: ``state``, ``controls``, ``residual``, ``eigenvalues``, ``modes``."""
        return {
            "state": self.state,
            "controls": self.controls,
            "altitude_ft": self.altitude,
            "residual": self.residual,
            "iterations": self.iterations,
            "eigenvalues": [[float(e.real), float(e.imag)] for e in self.eigenvalues],
            "modes": [m.to_json() for m in self.modes],
        }


def _check_finite(**values: float) -> None:
    for name, v in values.items():
        if not math.isfinite(v):
            raise ValueError(f"{name} must be a finite number, got {v!r}")


def _x8_derivative(x8: torch.Tensor, u: torch.Tensor, rho: torch.Tensor) -> torch.Tensor:
    params = default_params(dtype=_F64, device=x8.device)
    tail = torch.zeros(x8.shape[:-1] + (2,), dtype=_F64)  # chi, h: do not enter at fixed rho
    return wind_axis_derivatives(torch.cat((x8, tail), -1), u, params, rho=rho)[..., :8]


def linearize(x8: torch.Tensor, u: torch.Tensor, altitude: float):
    """Jacobians ``A = d x8_dot / d x8`` (8x8) and ``B = d x8_dot / d u`` (8x4) at a point."""
    rho = density(torch.tensor(altitude, dtype=_F64))
    A, B = torch.func.jacfwd(_x8_derivative, argnums=(0, 1))(x8.to(_F64), u.to(_F64), rho)
    return A, B


def _result(x8: torch.Tensor, u: torch.Tensor, altitude: float, sol) -> TrimResult:
    rho = density(torch.tensor(altitude, dtype=_F64))
    resid = float(_x8_derivative(x8, u, rho).abs().max())
    A, B = linearize(x8, u, altitude)
    eig = torch.linalg.eigvals(A)
    eig = eig[torch.argsort(eig.real)]
    return TrimResult(
        state=dict(zip(PAPER_STATE, (float(v) for v in x8))),
        controls=dict(zip(("de", "da", "dr", "thrust"), (float(v) for v in u))),
        altitude=altitude,
        residual=resid,
        iterations=sol.iterations,
        A=A,
        B=B,
        eigenvalues=eig,
        modes=mode_summary(A, x8),
    )


def trim_level(speed: float, altitude: float, *, tol: float = 1e-11) -> TrimResult:
    """Wings-level, straight and level flight at ``speed`` (ft/s) and ``altitude`` (ft).

    Unknowns alpha, de, T; residuals V_dot, alpha_dot, q_dot (beta, p, r, mu, gamma stay zero by
    symmetry and are part of the reported residual).
    """
    _check_finite(speed=speed, altitude=altitude)
    if speed <= 0:
        raise ValueError(f"speed must be > 0 ft/s, got {speed!r}")
    check_altitude(altitude)
    rho = density(torch.tensor(altitude, dtype=_F64))

    def pieces(z):
        alpha, de, T = z.unbind(-1)
        zero = torch.zeros_like(alpha)
        x8 = torch.stack(
            (torch.full_like(alpha, speed), alpha, zero, zero, zero, zero, zero, zero), -1
        )
        u = torch.stack((de, zero, zero, T), -1)
        return x8, u

    def residual(z):
        x8, u = pieces(z)
        d = _x8_derivative(x8, u, rho)
        return torch.stack((d[0], d[1], d[4]))

    z0 = torch.tensor((5 * DEG, -2 * DEG, 5000.0), dtype=_F64)
    sol = levenberg_marquardt(
        residual,
        z0,
        scale=torch.tensor((0.1, 0.1, 1e4), dtype=_F64),
        tol=tol,
        what=f"level trim at {speed} ft/s, {altitude} ft",
    )
    x8, u = pieces(sol.z)
    if not (-14 * DEG <= float(x8[1]) <= 90 * DEG):
        raise TrimError(
            f"level trim at {speed} ft/s needs alpha {float(x8[1]) / DEG:.1f} deg, "
            f"outside the aero data [-14, 90] deg"
        )
    return _result(x8, u, altitude, sol)


def spin_equilibrium(
    de: float,
    da: float = 0.0,
    dr: float = 0.0,
    thrust: float = IDLE_THRUST_LBF,
    *,
    altitude: float = 15_000.0,
    guess: tuple[float, ...] = SEED_S0,
    tol: float = 1e-11,
) -> TrimResult:
    """Equilibrium of all eight paper states for fixed controls (surfaces in rad, thrust lbf).

    The default guess is the paper's s0; the solution is a steady (helical) spin when the rates
    are large. Its stability follows from :attr:`TrimResult.eigenvalues`. If Levenberg-Marquardt
    stalls from ``guess`` it is retried once from :func:`orbit_average` of the guess.
    """
    _check_finite(de=de, da=da, dr=dr, thrust=thrust, altitude=altitude)
    check_altitude(altitude)
    if len(guess) != 8:
        raise ValueError(f"guess must have the 8 states {PAPER_STATE}, got {len(guess)} values")
    rho = density(torch.tensor(altitude, dtype=_F64))
    u = torch.tensor((de, da, dr, thrust), dtype=_F64)
    x0 = torch.tensor(guess, dtype=_F64)
    what = f"spin equilibrium for de={de:.4g} da={da:.4g} dr={dr:.4g} rad"
    solve = lambda z0: levenberg_marquardt(  # noqa: E731
        lambda x8: _x8_derivative(x8, u, rho),
        z0,
        scale=torch.tensor((100.0, 1, 1, 1, 1, 1, 1, 1), dtype=_F64),
        tol=tol,
        what=what,
    )
    try:
        sol = solve(x0)
    except TrimError as first:
        try:
            sol = solve(orbit_average(x0, u, altitude))
        except TrimError as second:
            raise TrimError(f"{first}; retried from the orbit average: {second}") from None
    return _result(sol.z, u, altitude, sol)


def orbit_average(
    x8: torch.Tensor,
    u: torch.Tensor,
    altitude: float,
    *,
    seconds: float = 30.0,
    settle: float = 10.0,
    dt: float = 0.05,
) -> torch.Tensor:
    """Time average of x8 along the body-axis simulation from ``x8`` with controls ``u``.

    A guess on an oscillation (the paper's s0 is one) often sits in a local minimum of the
    residual norm; the orbit's average lies near the equilibrium it circles. Altitude is held by
    freezing the density, as in the equilibrium problem. mu is averaged on the circle.
    """
    params = default_params(dtype=_F64)
    rho = density(torch.tensor(altitude, dtype=_F64))
    x = wind_to_body(torch.cat((x8.to(_F64), torch.tensor((0.0, altitude), dtype=_F64))))
    samples = []
    for k in range(round(seconds / dt)):
        x = plant_step(x, u, params, dt, rho=rho)
        if k * dt >= settle:
            samples.append(body_to_wind(x)[: len(PAPER_STATE)])
    if not samples:
        raise ValueError(f"orbit_average: seconds={seconds} must exceed settle={settle}")
    hist = torch.stack(samples)
    mean = hist.mean(0)
    mu = PAPER_STATE.index("mu")  # an angle: the circular mean
    mean[mu] = torch.atan2(torch.sin(hist[:, mu]).mean(), torch.cos(hist[:, mu]).mean())
    return mean


__all__ = [
    "SEED_S0",
    "TrimError",
    "TrimResult",
    "linearize",
    "orbit_average",
    "spin_equilibrium",
    "trim_level",
]
