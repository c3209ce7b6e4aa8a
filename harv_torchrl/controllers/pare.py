"""PARE, the manual spin recovery (Power idle, Aileron neutral, Rudder opposite the yaw rate,
Elevator forward), then a pull-out to the target alpha once the rotation stops.

Stateless switching on the rotation rate |omega| (rad/s): a spin weight
``w = clamp((|omega| - omega_stop) / omega_band, 0, 1)`` is 1 while the aircraft rotates and 0 once
it has stopped, so the law needs no memory and batches trivially:

- **P**ower: thrust is the env's constant (idle by default; the action has no throttle).
- **A**ileron: ``w * k_ail * sat(r / r_sat) * da_max`` (``k_ail = 0``: neutral, the textbook PARE)
  blended into wings levelling ``(1 - w) * sat(-k_mu * e_mu - k_p * p)`` once rotation stops.
- **R**udder: ``sat(k_r * r / r_sat) * dr_max``, the yawing moment opposite the yaw rate. The
  plant's effectiveness d(r_dot)/d(dr) is negative at the seed handover (-0.070 rad/s^2 per rad,
  ``tests/controllers/test_pare.py``), so the anti-spin rudder has the *same* sign as r
  (r < 0, a left spin, gives dr < 0); it fades with r and acts as a yaw damper afterwards.
- **E**levator: ``sat(de_trim + k_alpha * (alpha - alpha_d) + k_q * q)``: in the spin (alpha near
  70 deg against alpha_d = 17 deg) this is full forward stabilator (+10 deg); as alpha falls the
  same law becomes the pull-out to alpha_d, ``de_trim`` (rad) carrying the stabilator the
  pull-out needs so that alpha settles within the recovered tolerance.

Defaults were chosen on the seed spin (docs/evaluation.md, "The seed spin"). Source: the PARE
procedure of general-aviation and military spin-recovery training (e.g. NASA TP-1009; FAA-H-8083-3C
ch. 5); for the F/A-18 the real procedure is lateral stick *with* the spin, which ``k_ail > 0``
gives.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from ..dynamics import surface_bounds
from ..dynamics.frames import wrap_angle
from ..dynamics.state import OBS


class PareController(torch.nn.Module):
    """Batched PARE policy: reads ``"observation"`` (N, 11), writes ``"action"`` (N, 3) rad.

    Keyword Args:
        k_alpha (rad/rad), k_q (rad per rad/s), de_trim (rad): stabilator law.
        k_r, k_ail: rudder and aileron gains on ``r / r_sat`` (dimensionless, saturating).
        r_sat: yaw rate (rad/s) at which rudder/aileron reach full travel for gain 1.
        k_mu (rad/rad), k_p (rad per rad/s): wings levelling after the rotation stops.
        omega_stop, omega_band: rotation rate (rad/s) below which the spin phase is over, and
            the width of the blend.
    """

    def __init__(
        self,
        *,
        k_alpha: float = 8.0,
        k_q: float = 1.0,
        de_trim: float = -0.15,
        k_r: float = 1.0,
        k_ail: float = 0.0,
        r_sat: float = 0.3,
        k_mu: float = 1.0,
        k_p: float = 0.5,
        omega_stop: float = 0.25,
        omega_band: float = 0.25,
    ) -> None:
        super().__init__()
        if r_sat <= 0 or omega_band <= 0 or omega_stop < 0:
            raise ValueError(
                f"PareController: r_sat and omega_band must be > 0 and omega_stop "
                f">= 0, got {r_sat}, {omega_band}, {omega_stop}"
            )
        self.k_alpha, self.k_q, self.de_trim = k_alpha, k_q, de_trim
        self.k_r, self.k_ail, self.r_sat = k_r, k_ail, r_sat
        self.k_mu, self.k_p = k_mu, k_p
        self.omega_stop, self.omega_band = omega_stop, omega_band

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        obs = td["observation"]
        lo, hi = surface_bounds(dtype=obs.dtype, device=obs.device)
        alpha, p, q, r, mu = (obs[:, OBS[k]] for k in ("alpha", "p", "q", "r", "mu"))
        e_a = alpha - obs[:, OBS["alpha_d"]]
        e_mu = wrap_angle(mu - obs[:, OBS["mu_d"]])
        omega = torch.stack((p, q, r), -1).norm(dim=-1)
        w = ((omega - self.omega_stop) / self.omega_band).clamp(0, 1)
        de = self.de_trim + self.k_alpha * e_a + self.k_q * q
        yaw = (r / self.r_sat).clamp(-1, 1)
        da = w * self.k_ail * yaw * hi[1] + (1 - w) * (-self.k_mu * e_mu - self.k_p * p)
        dr = (self.k_r * r / self.r_sat).clamp(-1, 1) * hi[2]
        action = torch.stack((de, da, dr), -1)
        td.set("action", torch.maximum(torch.minimum(action, hi), lo))
        return td
