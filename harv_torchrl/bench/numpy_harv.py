"""The honest baseline: the HARV as the paper's authors would have written it, plain NumPy, one
aircraft, one Gymnasium env.

Written from ``docs/MODEL.md`` on Python floats and small NumPy arrays, sharing no code
with :mod:`harv_torchrl.dynamics` but the data file. It serves twice:

- the benchmark's baseline (``python -m harv_torchrl.bench``): what a single-aircraft NumPy
  implementation of these equations costs per control step;
- an independent implementation for the tests (``tests/bench/test_numpy_harv.py``: derivative
  and RK4 step against the torch plant to 1e-9 in float64 on random states).

State, controls and outputs use the layouts of :mod:`harv_torchrl.dynamics.state` (body state
``[u, v, w, p, q, r, e0..e3, north, east, h]``, controls ``[de, da, dr, T]``).
"""

from __future__ import annotations

import math

import numpy as np

from ..dynamics.params import load_table

DEG = math.pi / 180.0
FT = 0.3048
# US Standard Atmosphere 1976 below 86 km: layer base geopotential height (m), T (K),
# lapse (K/m), p (Pa)
_LAYERS = (
    (0.0, 288.15, -0.0065, 101_325.0),
    (11_000.0, 216.65, 0.0, 22_632.06),
    (20_000.0, 216.65, 0.001, 5_474.889),
    (32_000.0, 228.65, 0.0028, 868.0187),
    (47_000.0, 270.65, 0.0, 110.9063),
    (51_000.0, 270.65, -0.0028, 66.93887),
    (71_000.0, 214.65, -0.002, 3.956420),
)
_R0, _G0, _M, _RSTAR = 6_356_766.0, 9.80665, 0.0289644, 8.31432


def density(h_ft: float) -> float:
    """Air density (slug/ft^3) at geometric altitude ``h_ft``."""
    z = h_ft * FT
    H = _R0 * z / (_R0 + z)
    Hb, Tb, L, Pb = _LAYERS[0]
    for layer in _LAYERS[1:]:
        if H >= layer[0]:
            Hb, Tb, L, Pb = layer
    T = Tb + L * (H - Hb)
    if L == 0.0:
        P = Pb * math.exp(-_G0 * _M * (H - Hb) / (_RSTAR * Tb))
    else:
        P = Pb * (Tb / T) ** (_G0 * _M / (_RSTAR * L))
    rho = P / (_RSTAR / _M * T)  # kg/m^3
    return rho * FT**3 / 14.5939029


class NumpyHarv:
    """The nominal HARV: :meth:`derivative`, :meth:`step` (RK4) and :meth:`outputs`."""

    def __init__(self) -> None:
        raw = load_table()
        a = raw["airframe"]
        self.S, self.b, self.cbar = a["S_ft2"], a["b_ft"], a["cbar_ft"]
        self.m, self.g = a["mass_slug"], a["g_ftps2"]
        self.Ixx, self.Iyy, self.Izz, self.Ixz = (
            a["Ixx_slugft2"],
            a["Iyy_slugft2"],
            a["Izz_slugft2"],
            a["Ixz_slugft2"],
        )
        self.xref, self.zref = a["xref_ft"], a["zref_ft"]
        self.alpha0 = raw["alpha_deg"][0]
        self.table = np.array(list(raw["columns"].values()), dtype=np.float64).T  # (27, 33)
        # Columns: lateral (CY, Cl, Cn) x [beta, p, r, da, del, der, dr], then longitudinal
        # (CD, CL, Cm) x [0, q, del, der], as the table orders them.

    # -- aerodynamics ---------------------------------------------------------------------
    def coefficients(
        self,
        alpha: float,
        beta: float,
        V: float,
        p: float,
        q: float,
        r: float,
        de: float,
        da: float,
        dr: float,
    ) -> tuple[float, ...]:
        """CD, CL, CY, Cl, Cm, Cn (derivatives per degree in the table)."""
        x = (alpha / DEG - self.alpha0) / 4.0
        n = self.table.shape[0]
        i = min(max(int(math.floor(x)), 0), n - 2)
        f = min(max(x - i, 0.0), 1.0)
        c = self.table[i] + f * (self.table[i + 1] - self.table[i])
        Vs = max(V, 1.0)
        kb = self.b / (2.0 * Vs) / DEG
        kq = self.cbar / (2.0 * Vs) / DEG
        lat = np.array([beta / DEG, kb * p, kb * r, da / DEG, de / DEG, de / DEG, dr / DEG])
        lon = np.array([1.0, kq * q, de / DEG, de / DEG])
        CY, Cl, Cn = c[:21].reshape(3, 7) @ lat
        CD, CL, Cm = c[21:].reshape(3, 4) @ lon
        return CD, CL, CY, Cl, Cm, Cn

    # -- equations of motion --------------------------------------------------------------
    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """dx/dt of a body state ``(13,)`` with controls ``(4,)``."""
        uu, vv, ww, p, q, r, e0, e1, e2, e3 = (float(v) for v in x[:10])
        h = float(x[12])
        de, da, dr, thrust = (float(v) for v in u)
        V = math.sqrt(uu * uu + vv * vv + ww * ww)
        alpha = math.atan2(ww, uu)
        beta = math.atan2(vv, math.sqrt(uu * uu + ww * ww))
        qbar = 0.5 * density(h) * V * V
        CD, CL, CY, Cl, Cm, Cn = self.coefficients(alpha, beta, V, p, q, r, de, da, dr)
        qS = qbar * self.S
        D, L, Y = qS * CD, qS * CL, qS * CY
        ca, sa = math.cos(alpha), math.sin(alpha)
        # moments about the cg: the reference point is xref ahead, zref below it
        lm = qS * self.b * Cl + self.zref * Y
        mm = qS * self.cbar * Cm - self.xref * (L * ca + D * sa) + self.zref * (D * ca - L * sa)
        nm = qS * self.b * Cn - self.xref * Y
        # forces along body axes: drag and lift rotated by alpha, thrust along x
        Fx, Fy, Fz = -D * ca + L * sa + thrust, Y, -D * sa - L * ca
        # gravity: the NED down axis in body coordinates
        gx = 2.0 * (e1 * e3 - e0 * e2)
        gy = 2.0 * (e2 * e3 + e0 * e1)
        gz = e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3
        du = Fx / self.m + self.g * gx - (q * ww - r * vv)
        dv = Fy / self.m + self.g * gy - (r * uu - p * ww)
        dw = Fz / self.m + self.g * gz - (p * vv - q * uu)
        # Euler's equations with the product of inertia Ixz
        Ixx, Iyy, Izz, Ixz = self.Ixx, self.Iyy, self.Izz, self.Ixz
        det = Ixx * Izz - Ixz * Ixz
        hx = lm + Ixz * p * q + (Iyy - Izz) * q * r
        hz = nm + (Ixx - Iyy) * p * q - Ixz * q * r
        dp = (Izz * hx + Ixz * hz) / det
        dq = (mm + (Izz - Ixx) * p * r + Ixz * (r * r - p * p)) / Iyy
        drr = (Ixz * hx + Ixx * hz) / det
        # quaternion kinematics, e' = e (x) (0, omega) / 2
        de0 = 0.5 * (-e1 * p - e2 * q - e3 * r)
        de1 = 0.5 * (e0 * p + e2 * r - e3 * q)
        de2 = 0.5 * (e0 * q - e1 * r + e3 * p)
        de3 = 0.5 * (e0 * r + e1 * q - e2 * p)
        # position rates: body velocity rotated into NED; altitude is up
        vn = (
            (e0 * e0 + e1 * e1 - e2 * e2 - e3 * e3) * uu
            + 2 * (e1 * e2 - e0 * e3) * vv
            + 2 * (e1 * e3 + e0 * e2) * ww
        )
        ve = (
            2 * (e1 * e2 + e0 * e3) * uu
            + (e0 * e0 - e1 * e1 + e2 * e2 - e3 * e3) * vv
            + 2 * (e2 * e3 - e0 * e1) * ww
        )
        vd = (
            2 * (e1 * e3 - e0 * e2) * uu
            + 2 * (e2 * e3 + e0 * e1) * vv
            + (e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3) * ww
        )
        return np.array([du, dv, dw, dp, dq, drr, de0, de1, de2, de3, vn, ve, -vd])

    def step(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """One RK4 step with the controls held, the quaternion renormalised."""
        k1 = self.derivative(x, u)
        k2 = self.derivative(x + 0.5 * dt * k1, u)
        k3 = self.derivative(x + 0.5 * dt * k2, u)
        k4 = self.derivative(x + dt * k3, u)
        y = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        y[6:10] /= math.sqrt(float(y[6:10] @ y[6:10]))
        return y

    @staticmethod
    def outputs(x: np.ndarray) -> np.ndarray:
        """V, alpha, beta, p, q, r, mu, gamma, chi, phi, theta, psi, h."""
        uu, vv, ww, p, q, r, e0, e1, e2, e3 = (float(v) for v in x[:10])
        V = math.sqrt(uu * uu + vv * vv + ww * ww)
        alpha = math.atan2(ww, uu)
        beta = math.atan2(vv, math.sqrt(uu * uu + ww * ww))
        down = np.array(
            [
                2 * (e1 * e3 - e0 * e2),
                2 * (e2 * e3 + e0 * e1),
                e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3,
            ]
        )
        ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
        xw = np.array([ca * cb, sb, sa * cb])
        yw = np.array([-ca * sb, cb, -sa * sb])
        zw = np.array([-sa, 0.0, ca])
        dx, dy, dz = float(xw @ down), float(yw @ down), float(zw @ down)
        mu = math.atan2(dy, dz)
        gamma = math.atan2(-dx, math.sqrt(dy * dy + dz * dz))
        a, b, c = float(xw[0]), float(xw[1]), float(xw[2])  # wind x axis, body frame
        vn = (
            (e0 * e0 + e1 * e1 - e2 * e2 - e3 * e3) * a
            + 2 * (e1 * e2 - e0 * e3) * b
            + 2 * (e1 * e3 + e0 * e2) * c
        )
        ve = (
            2 * (e1 * e2 + e0 * e3) * a
            + (e0 * e0 - e1 * e1 + e2 * e2 - e3 * e3) * b
            + 2 * (e2 * e3 - e0 * e1) * c
        )
        chi = math.atan2(ve, vn)
        phi = math.atan2(2 * (e0 * e1 + e2 * e3), 1 - 2 * (e1 * e1 + e2 * e2))
        theta = math.asin(min(max(2 * (e0 * e2 - e1 * e3), -1.0), 1.0))
        psi = math.atan2(2 * (e0 * e3 + e1 * e2), 1 - 2 * (e2 * e2 + e3 * e3))
        return np.array([V, alpha, beta, p, q, r, mu, gamma, chi, phi, theta, psi, float(x[12])])


def _gym():
    import gymnasium as gym

    return gym


class NumpyHarvGymEnv(_gym().Env):
    """The training task (spin handovers, 60 s episodes, the paper's two-phase reward, the
    envelope terminations) on :class:`NumpyHarv`, one aircraft, stepped from Python.

    ``initial_states`` ``(n, 13)`` body states to reset to (a row at random each episode);
    the observation, action and limits are those of ``HarvSpin-v0``: ``[V, alpha, beta, p, q,
    r, mu, gamma, alpha_d, beta_d, mu_d]`` and ``[de, da, dr]`` rad, idle thrust."""

    metadata = {"render_modes": []}
    LIMITS = ((-25.0 * DEG, 10.0 * DEG), (-25.0 * DEG, 25.0 * DEG), (-30.0 * DEG, 30.0 * DEG))

    def __init__(
        self,
        initial_states: np.ndarray,
        *,
        control_period: float = 0.1,
        dt: float = 0.01,
        max_seconds: float = 60.0,
        target_alpha: float = 0.3,
        thrust: float = 1000.0,
    ) -> None:
        gym = _gym()
        self.plant = NumpyHarv()
        self.states = np.asarray(initial_states, dtype=np.float64).reshape(-1, 13)
        self.substeps = round(control_period / dt)
        self.dt, self.max_steps = dt, round(max_seconds / control_period)
        self.target = np.array([target_alpha, 0.0, 0.0])
        self.thrust = thrust
        lo = np.array([a for a, _ in self.LIMITS], dtype=np.float32)
        hi = np.array([b for _, b in self.LIMITS], dtype=np.float32)
        self.lo, self.hi = lo.astype(np.float64), hi.astype(np.float64)
        self.u_max = np.maximum(np.abs(self.lo), np.abs(self.hi))
        self.action_space = gym.spaces.Box(lo, hi, dtype=np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(11,), dtype=np.float32)
        self.x = self.states[0].copy()
        self.k = 0

    def _obs(self, y: np.ndarray) -> np.ndarray:
        return np.concatenate((y[:8], self.target)).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.x = self.states[int(self.np_random.integers(len(self.states)))].copy()
        self.k = 0
        return self._obs(self.plant.outputs(self.x)), {}

    def step(self, action):
        u = np.clip(np.asarray(action, dtype=np.float64), self.lo, self.hi)
        uu = np.append(u, self.thrust)
        for _ in range(self.substeps):
            self.x = self.plant.step(self.x, uu, self.dt)
        self.k += 1
        y = self.plant.outputs(self.x)
        V, alpha, beta, p, q, r, mu = (float(v) for v in y[:7])
        rate_sq = p * p + q * q + r * r
        e_a, e_b = alpha - self.target[0], beta - self.target[1]
        e_mu = (mu - self.target[2] + math.pi) % (2 * math.pi) - math.pi
        coupling = abs(p * q) + abs(q * r) + abs(p * r)
        if math.sqrt(rate_sq) < 0.17:  # phase 2: track the targets, bonuses, action energy
            reward = (
                -e_a * e_a
                - 0.3 * e_a * q
                - 0.05 * (rate_sq + coupling)
                + 5.0 * (abs(e_a) < 0.017)
                + 3.0 * (abs(e_b) < 0.017)
                + 3.0 * (abs(e_mu) < 0.017)
                - float(((u / self.u_max) ** 2).sum())
            )
        else:  # phase 1: arrest the rotation
            reward = -rate_sq - 0.3 * coupling
        h = float(y[12])
        failed = not (
            -14.0 * DEG <= alpha <= 90.0 * DEG
            and 60.0 <= V <= 1500.0
            and h >= 0.0
            and np.isfinite(self.x).all()
        )
        truncated = self.k >= self.max_steps and not failed
        return self._obs(y), reward, failed, truncated, {}
