"""Sliding-mode spin recovery: an outer loop on the wind angles and an inner sliding-mode loop on
the body rates, with the rate dynamics taken from the differentiable plant at every step.

Structure (two-time-scale, as in high-alpha dynamic-inversion and sliding-mode flight control):

1. **Outer loop** (slow: alpha, beta, mu errors -> body-rate command omega_c, rad/s).
   With e_alpha = alpha - alpha_d, e_beta = beta - beta_d, e_mu = wrap(mu - mu_d):
   the pitch-rate command inverts the alpha kinematics, ``q_c = -k_alpha e_alpha - (alpha_dot -
   q)`` (alpha_dot from the plant's body-state derivative, so the pull-out carries the
   flight-path curvature and alpha converges without a steady error), and the stability-axis roll
   and yaw rates are ``p_s,c = -k_mu e_mu``, ``r_s,c = k_beta e_beta``, mapped to body axes
   ``p_c = p_s,c cos(alpha) - r_s,c sin(alpha)``, ``r_c = p_s,c sin(alpha) + r_s,c cos(alpha)``.
   While the aircraft still rotates (|omega| above ``spin_rate``), the lateral commands are faded
   out (weight ``clamp((spin_rate - |omega|) / spin_rate * 2, 0, 1)``): first stop the rotation,
   then level the wings (mu is ill-defined in the near-vertical descent of a spin anyway). Every
   command is clamped to +/- ``rate_limit``.
2. **Inner loop** (fast: omega -> surfaces). Sliding variable ``s = omega - omega_c`` (N, 3);
   reaching law ``s_dot = -lam * s - K * sat(s / phi)`` with the boundary layer ``phi``
   (Slotine & Li 1991, sec. 7.2: sat instead of sign against chattering). The rate dynamics are
   control-affine in the surfaces, ``omega_dot = f(x, u0) + G(x) (u - u0)``, with
   ``f`` and ``G = d omega_dot / d u`` from the plant's autograd Jacobian at the current surfaces
   u0. The surface command solves ``G du = s_dot_d - f`` with a Tikhonov-damped pseudo-inverse on
   surfaces normalised by their travel, ``du_n = G_n^T (G_n G_n^T + damping I)^{-1} (...)``, so
   where the effectiveness vanishes (high alpha, low dynamic pressure) the command stays bounded
   instead of blowing up; the result is saturated to the position limits.

The model inside the controller is the *nominal* airframe by default (``model="nominal"``): in
the robustness study the true aircraft's derivatives, mass and inertia differ from it by up to
+/-20 %, and the controller does not know by how much. ``model="aircraft"`` reads each aircraft's
own parameters from the tensordict instead (a perfect-model upper bound).

Gains are keyword arguments (``SlidingModeController(**cfg)`` takes a Hydra/dict config) and
default to values tuned on the seed spin (see docs/evaluation.md, "The seed spin").

References: J.-J. E. Slotine and W. Li, *Applied Nonlinear Control*, Prentice Hall, 1991, ch. 7;
Y. Shtessel, C. Edwards, L. Fridman, A. Levant, *Sliding Mode Control and Observation*,
Birkhauser, 2014, ch. 1-2; the sliding-mode comparison controller of Sayyed, Konar & Sinha (the
paper this project reproduces) and the public F/A-18 HARV sliding-mode flat-spin recovery work
(github.com/H0-Mir/smc-flat-spin); damped least squares: Nakamura & Hanafusa, *J. Dyn. Sys. Meas.
Control* 108, 1986.
"""

from __future__ import annotations

from typing import Literal

import torch
from tensordict import TensorDictBase

from ..dynamics import surface_bounds
from ..dynamics.frames import wrap_angle
from ..dynamics.state import BODY, OBS, RATES
from ._plant import nominal_params, plant_params, rate_dynamics, thrust


class SlidingModeController(torch.nn.Module):
    """Batched SMC policy: reads ``"observation"`` (N, 11), ``"plant_state"`` (N, 13),
    ``"surfaces"`` (N, 3) and ``("params", ...)``; writes ``"action"`` (N, 3) rad.

    Keyword Args:
        k_alpha, k_beta, k_mu: outer-loop bandwidths, 1/s.
        rate_limit: clamp of each body-rate command, rad/s.
        spin_rate: |omega| (rad/s) above which the lateral outer loop is faded out.
        lam: linear part of the reaching law, 1/s.
        K: switching gain, rad/s^2 (per axis, broadcast).
        phi: boundary-layer width, rad/s.
        damping: Tikhonov damping of the pseudo-inverse, (rad/s^2)^2 on normalised surfaces.
        model: ``"nominal"`` (the design model) or ``"aircraft"`` (each aircraft's true params).
    """

    def __init__(
        self,
        *,
        k_alpha: float = 1.5,
        k_beta: float = 1.0,
        k_mu: float = 1.0,
        rate_limit: float = 0.6,
        spin_rate: float = 0.8,
        lam: float = 2.0,
        K: float = 1.0,
        phi: float = 0.1,
        damping: float = 0.001,
        model: Literal["nominal", "aircraft"] = "nominal",
    ) -> None:
        super().__init__()
        if model not in ("nominal", "aircraft"):
            raise ValueError(
                f"SlidingModeController: model={model!r} is not one of ('nominal', 'aircraft')"
            )
        self.model = model
        for name, v in dict(
            k_alpha=k_alpha,
            k_beta=k_beta,
            k_mu=k_mu,
            rate_limit=rate_limit,
            spin_rate=spin_rate,
            phi=phi,
        ).items():
            if not v > 0:
                raise ValueError(f"SlidingModeController: {name} must be > 0, got {v}")
        if lam < 0 or K < 0 or damping < 0:
            raise ValueError(
                f"SlidingModeController: lam, K, damping must be >= 0, got {lam}, {K}, {damping}"
            )
        self.k_alpha, self.k_beta, self.k_mu = k_alpha, k_beta, k_mu
        self.rate_limit, self.spin_rate = rate_limit, spin_rate
        self.lam, self.K, self.phi, self.damping = lam, K, phi, damping

    def rate_command(self, obs: torch.Tensor, x: torch.Tensor, xdot: torch.Tensor) -> torch.Tensor:
        """Outer loop: body-rate command ``(N, 3)`` rad/s."""
        alpha, beta, p, q, r, mu = (obs[:, OBS[k]] for k in ("alpha", "beta", "p", "q", "r", "mu"))
        e_a = alpha - obs[:, OBS["alpha_d"]]
        e_b = beta - obs[:, OBS["beta_d"]]
        e_mu = wrap_angle(mu - obs[:, OBS["mu_d"]])
        iu, iw = BODY["u"], BODY["w"]
        u, w = x[:, iu], x[:, iw]
        alpha_dot = (u * xdot[:, iw] - w * xdot[:, iu]) / (u**2 + w**2).clamp_min(1.0)
        lim = self.rate_limit
        q_c = (-self.k_alpha * e_a - (alpha_dot - q)).clamp(-lim, lim)
        omega = torch.stack((p, q, r), -1).norm(dim=-1)
        level = ((self.spin_rate - omega) / self.spin_rate * 2).clamp(0, 1)
        ps_c = (-self.k_mu * e_mu).clamp(-lim, lim) * level
        rs_c = (self.k_beta * e_b).clamp(-lim, lim) * level
        ca, sa = torch.cos(alpha), torch.sin(alpha)
        return torch.stack((ps_c * ca - rs_c * sa, q_c, ps_c * sa + rs_c * ca), -1)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        x, u0, obs = td["plant_state"], td["surfaces"], td["observation"]
        lo, hi = surface_bounds(dtype=x.dtype, device=x.device)
        scale = torch.maximum(lo.abs(), hi.abs())
        with torch.enable_grad():
            params = plant_params(td) if self.model == "aircraft" else nominal_params(x)
            f, G, xdot = rate_dynamics(x.detach(), u0.detach(), thrust(td), params)
        f, G, xdot = f.detach(), G.detach(), xdot.detach()
        s = x[:, RATES] - self.rate_command(obs, x, xdot)
        s_dot = -self.lam * s - self.K * (s / self.phi).clamp(-1, 1)
        Gn = G * scale
        eye = torch.eye(3, dtype=x.dtype, device=x.device)
        rhs = torch.linalg.solve(
            Gn @ Gn.transpose(-1, -2) + self.damping * eye, (s_dot - f).unsqueeze(-1)
        )
        du = (Gn.transpose(-1, -2) @ rhs).squeeze(-1) * scale
        td.set("action", torch.maximum(torch.minimum(u0 + du, hi), lo))
        return td
