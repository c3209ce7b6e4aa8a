"""One aircraft, compiled: the plant's equations on float64 scalars, compiled by Numba.

The batched plant (:mod:`.equations`) is the right tool for thousands of aircraft, but on one it
spends its time dispatching some 200 small torch ops per derivative (about 2 ms an RK4 step
eagerly, 0.2 ms compiled). This module writes the same equations of ``docs/MODEL.md`` for one
aircraft on float64 scalars, and Numba compiles them to machine code on first use (cached on
disk, a few seconds once), so a whole control period of RK4 steps is one call of tens of
microseconds: the single-aircraft path (:mod:`harv_torchrl.envs.single`). Same physics, not a
port of a different model: it reads the same table and airframe (:func:`constants` of a
:class:`~.params.HarvParams`); the tests hold it to the torch plant to 1e-12 per step on random
states and the twin to the batched env to 1e-6 over a 30 s closed-loop flight. Without Numba
(an unsupported platform) the same functions run as plain Python, about 300 times slower.
"""

from __future__ import annotations

import math

import numpy as np

from .atmosphere import (
    _H_BASE,
    _LAPSE,
    _P_BASE,
    _T_BASE,
    FT,
    G0,
    KG_M3_TO_SLUG_FT3,
    M_AIR,
    R0_M,
    R_AIR,
    R_STAR,
)
from .params import RAD2DEG, THRUST_LAPSE, HarvParams

try:
    import numba

    def _jit(fn):
        return numba.njit(cache=True, nogil=True)(fn)

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is missing

    def _jit(fn):
        fn.py_func = fn
        return fn

    HAVE_NUMBA = False

#: Entries of the constants vector (:func:`constants`).
CONSTANTS: tuple[str, ...] = (
    "S",
    "b",
    "cbar",
    "mass",
    "Ixx",
    "Iyy",
    "Izz",
    "Ixz",  # in the rigid-body equations (0 with principal_axes)
    "xref",
    "zref",
    "g",
    "alpha0_deg",
    "alpha_step_deg",
)
# the standard atmosphere's layers: base height (m), temperature (K), lapse (K/m), pressure (Pa)
_ATM = np.array((_H_BASE, _T_BASE, _LAPSE, _P_BASE), dtype=np.float64)
_ATM_EXP = G0 * M_AIR / R_STAR  # g0 M / R*


def constants(params: HarvParams) -> tuple[np.ndarray, np.ndarray]:
    """``(k, table)``: the float64 constants vector in :data:`CONSTANTS` order and the ``(27,
    33)`` derivative table of one airframe (``params`` scalars, e.g. an env's nominal params
    with one aircraft's mass and inertia)."""

    def f(name: str) -> float:
        return float(getattr(params, name).detach().reshape(-1)[0])

    a = params.alpha_deg.detach().double().cpu()
    k = [f(n) for n in CONSTANTS[:11]] + [float(a[0]), float(a[1] - a[0])]
    if params.principal_axes:
        k[CONSTANTS.index("Ixz")] = 0.0
    table = np.ascontiguousarray(params.table.detach().double().cpu().numpy())
    return np.array(k, dtype=np.float64), table


@_jit
def density(h_ft):
    """Air density (slug/ft^3) at geometric altitude ``h_ft``, :func:`.atmosphere.density`."""
    h_m = h_ft * FT
    H = R0_M * h_m / (R0_M + h_m)
    i = 0
    for j in range(1, 7):
        if _ATM[0, j] <= H:
            i = j
    Hb, Tb, L, Pb = _ATM[0, i], _ATM[1, i], _ATM[2, i], _ATM[3, i]
    T = Tb + L * (H - Hb)
    if L == 0.0:
        P = Pb * math.exp(-_ATM_EXP * (H - Hb) / Tb)
    else:
        P = Pb * (Tb / T) ** (_ATM_EXP / L)
    return P / (R_AIR * T) * KG_M3_TO_SLUG_FT3


@_jit
def derivative(x, u, k, table, scale, out):
    """Write dx/dt of the body state ``x`` (13,) with controls ``u`` [de, da, dr, T] into
    ``out`` (13,): :func:`.equations.state_derivative` for one aircraft; ``scale`` (33,) the
    airframe's factors on the table columns."""
    uu, vv, ww, p, q, r = x[0], x[1], x[2], x[3], x[4], x[5]
    e0, e1, e2, e3 = x[6], x[7], x[8], x[9]
    V = math.sqrt(uu * uu + vv * vv + ww * ww)
    alpha = math.atan2(ww, uu)
    beta = math.atan2(vv, math.sqrt(uu * uu + ww * ww))
    qbar = 0.5 * density(x[12]) * V * V
    S, b, cbar, m, Ixx, Iyy, Izz, Ixz, xref, zref, g = (
        k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8], k[9], k[10],
    )  # fmt: skip
    # table row and fraction, as aero.interpolate_table (a NaN alpha reads row 0)
    n = table.shape[0]
    xa = (alpha * RAD2DEG - k[11]) / k[12]
    fl = np.floor(xa) if xa == xa else 0.0
    i = int(min(max(fl, 0.0), n - 2.0))
    f = min(max(xa - i, 0.0), 1.0)
    Vs = max(V, 1.0)
    kb = b / (2.0 * Vs) * RAD2DEG
    kq = cbar / (2.0 * Vs) * RAD2DEG
    de, da, dr = u[0] * RAD2DEG, u[1] * RAD2DEG, u[2] * RAD2DEG
    lat0, lat1, lat2, lat3 = beta * RAD2DEG, kb * p, kb * r, da
    lat4, lat6 = de, dr
    c = np.empty(33)
    for j in range(33):
        lo = table[i, j]
        c[j] = (lo + f * (table[i + 1, j] - lo)) * scale[j]
    co = np.empty(6)  # CY, Cl, Cn, CD, CL, Cm
    for a in range(3):
        o = 7 * a
        co[a] = (
            c[o] * lat0
            + c[o + 1] * lat1
            + c[o + 2] * lat2
            + c[o + 3] * lat3
            + c[o + 4] * lat4
            + c[o + 5] * lat4
            + c[o + 6] * lat6
        )
        o = 21 + 4 * a
        co[3 + a] = c[o] + c[o + 1] * (kq * q) + c[o + 2] * de + c[o + 3] * de
    CY, Cl, Cn, CD, CL, Cm = co[0], co[1], co[2], co[3], co[4], co[5]
    qS = qbar * S
    D, L, Y = qS * CD, qS * CL, qS * CY
    ca, sa = math.cos(alpha), math.sin(alpha)
    lm = qS * b * Cl + zref * Y
    mm = qS * cbar * Cm - xref * (L * ca + D * sa) + zref * (-L * sa + D * ca)
    nm = qS * b * Cn - xref * Y
    Fx, Fy, Fz = -D * ca + L * sa + u[3], Y, -D * sa - L * ca
    gx = 2.0 * (e1 * e3 - e0 * e2)
    gy = 2.0 * (e2 * e3 + e0 * e1)
    gz = e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3
    out[0] = Fx / m + g * gx - (q * ww - r * vv)
    out[1] = Fy / m + g * gy - (r * uu - p * ww)
    out[2] = Fz / m + g * gz - (p * vv - q * uu)
    gam = Ixx * Izz - Ixz * Ixz
    roll = lm + Ixz * p * q + (Iyy - Izz) * q * r
    yaw = nm + (Ixx - Iyy) * p * q - Ixz * q * r
    out[3] = (Izz * roll + Ixz * yaw) / gam
    out[4] = (mm + (Izz - Ixx) * p * r + Ixz * (r * r - p * p)) / Iyy
    out[5] = (Ixz * roll + Ixx * yaw) / gam
    out[6] = 0.5 * (-e1 * p - e2 * q - e3 * r)
    out[7] = 0.5 * (e0 * p + e2 * r - e3 * q)
    out[8] = 0.5 * (e0 * q - e1 * r + e3 * p)
    out[9] = 0.5 * (e0 * r + e1 * q - e2 * p)
    out[10] = (
        (e0 * e0 + e1 * e1 - e2 * e2 - e3 * e3) * uu
        + 2.0 * (e1 * e2 - e0 * e3) * vv
        + 2.0 * (e1 * e3 + e0 * e2) * ww
    )
    out[11] = (
        2.0 * (e1 * e2 + e0 * e3) * uu
        + (e0 * e0 - e1 * e1 + e2 * e2 - e3 * e3) * vv
        + 2.0 * (e2 * e3 - e0 * e1) * ww
    )
    out[12] = -(
        2.0 * (e1 * e3 - e0 * e2) * uu
        + 2.0 * (e2 * e3 + e0 * e1) * vv
        + (e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3) * ww
    )


@_jit
def step(x, u, k, table, scale, dt, euler):
    """One plant step of ``dt`` (RK4, or explicit Euler with ``euler``) with ``u`` held and the
    quaternion renormalised: :func:`.integrators.plant_step` for one aircraft; a new array."""
    k1 = np.empty(13)
    derivative(x, u, k, table, scale, k1)
    if euler:
        y = x + dt * k1
    else:
        k2, k3, k4 = np.empty(13), np.empty(13), np.empty(13)
        derivative(x + 0.5 * dt * k1, u, k, table, scale, k2)
        derivative(x + 0.5 * dt * k2, u, k, table, scale, k3)
        derivative(x + dt * k3, u, k, table, scale, k4)
        y = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    nq = math.sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9])
    for j in range(6, 10):
        y[j] = y[j] / nq
    return y


@_jit
def fly_period(
    x,
    surfaces,
    throttle,
    acting,
    thr_acting,
    idle,
    k,
    table,
    scale,
    dt,
    substeps,
    euler,
    rate_limited,
    use_throttle,
    rate,
    lo,
    hi,
    max_thrust,
    spool,
    rho0,
):
    """One control period, :func:`harv_torchrl.envs.period.fly_period` for one aircraft: returns
    ``(x, surfaces, throttle)`` after ``substeps`` plant steps with the surface command
    ``acting`` (3,) and throttle command ``thr_acting`` held; surfaces follow ideally or through
    the rate limit ``rate`` (3,) rad/s, the throttle spools by ``spool`` per step; ``rho0`` the
    sea-level density of the thrust lapse."""
    u = np.empty(4)
    s = surfaces.copy()
    for _ in range(substeps):
        for j in range(3):
            if rate_limited:
                target = max(min(acting[j], hi[j]), lo[j])
                d = max(min(target - s[j], rate[j] * dt), -rate[j] * dt)
                s[j] = s[j] + d
            else:
                s[j] = acting[j]
            u[j] = s[j]
        thrust = idle
        if use_throttle:
            if rate_limited:
                throttle = throttle + max(min(thr_acting - throttle, spool), -spool)
            else:
                throttle = thr_acting
            available = max(max_thrust * (density(x[12]) / rho0) ** THRUST_LAPSE, idle)
            thrust = idle + throttle * (available - idle)
        u[3] = thrust
        x = step(x, u, k, table, scale, dt, euler)
    return x, s, throttle


@_jit
def outputs(x, out):
    """Write the 13 plant outputs of ``x`` into ``out`` in
    :data:`~harv_torchrl.dynamics.state.OUTPUTS` order (V, alpha, beta, p, q, r, mu, gamma, chi,
    phi, theta, psi, h): :func:`.frames.flight_outputs` for one aircraft."""
    uu, vv, ww = x[0], x[1], x[2]
    e0, e1, e2, e3 = x[6], x[7], x[8], x[9]
    V = math.sqrt(uu * uu + vv * vv + ww * ww)
    alpha = math.atan2(ww, uu)
    beta = math.atan2(vv, math.sqrt(uu * uu + ww * ww))
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    dx0 = 2.0 * (e1 * e3 - e0 * e2)
    dy0 = 2.0 * (e2 * e3 + e0 * e1)
    dz0 = e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3
    d0 = ca * cb * dx0 + sb * dy0 + sa * cb * dz0
    d1 = -ca * sb * dx0 + cb * dy0 - sa * sb * dz0
    d2 = -sa * dx0 + ca * dz0
    mu = math.atan2(d1, d2)
    gamma = math.atan2(-d0, math.sqrt(d1 * d1 + d2 * d2))
    a, bb, c = ca * cb, sb, sa * cb
    vn = (
        (e0 * e0 + e1 * e1 - e2 * e2 - e3 * e3) * a
        + 2.0 * (e1 * e2 - e0 * e3) * bb
        + 2.0 * (e1 * e3 + e0 * e2) * c
    )
    ve = (
        2.0 * (e1 * e2 + e0 * e3) * a
        + (e0 * e0 - e1 * e1 + e2 * e2 - e3 * e3) * bb
        + 2.0 * (e2 * e3 - e0 * e1) * c
    )
    out[0], out[1], out[2] = V, alpha, beta
    out[3], out[4], out[5] = x[3], x[4], x[5]
    out[6], out[7], out[8] = mu, gamma, math.atan2(ve, vn)
    out[9] = math.atan2(2.0 * (e0 * e1 + e2 * e3), 1.0 - 2.0 * (e1 * e1 + e2 * e2))
    out[10] = math.asin(min(max(2.0 * (e0 * e2 - e1 * e3), -1.0), 1.0))
    out[11] = math.atan2(2.0 * (e0 * e3 + e1 * e2), 1.0 - 2.0 * (e2 * e2 + e3 * e3))
    out[12] = x[12]
