"""The paper's seed spin (``docs/MODEL.md`` section 5): the constants every layer shares.

s0 = [V, alpha, beta, p, q, r, mu, gamma] = [0.186*1116 ft/s, 1.2375, 0.0382, -0.6163, 0.1784,
-1.4645 rad/s, -1.3508, -1.5075 rad] (the paper's section IV), chi = 0, at h0 = 15,000 ft.
Pro-spin controls (stabilator -25 deg, aileron and rudder neutral, idle thrust) are held for
30 s; then the controller takes over (near 7,900 ft with this data; the paper reports recovery
starting near 8,500 ft).

Nothing here depends on the rest of the package beyond :mod:`harv_torchrl.dynamics`: the trim
solver (its spin-equilibrium guess), the env's spin bank, the scenarios and the controllers all
import these.
"""

from __future__ import annotations

import torch

from ..dynamics import DEG, wind_to_body

#: The paper's initial spin state s0: [V, alpha, beta, p, q, r, mu, gamma] (ft/s, rad, rad/s).
SEED_S0: tuple[float, ...] = (
    0.186 * 1116,
    1.2375,
    0.0382,
    -0.6163,
    0.1784,
    -1.4645,
    -1.3508,
    -1.5075,
)
#: Altitude of s0 (ft).
SEED_ALTITUDE_FT: float = 15_000.0
#: Seconds the pro-spin controls are held before the handover.
HOLD_SECONDS: float = 30.0
#: alpha_d (rad) of every evaluated aircraft (the paper's evaluation): the seed spin, the
#: benchmark's scenarios, the trainer's periodic evaluation and the open-loop simulator.
EVAL_TARGET_ALPHA: float = 0.3
#: The pro-spin surfaces held from s0: [de, da, dr] (rad).
PRO_SPIN_SURFACES: tuple[float, float, float] = (-25.0 * DEG, 0.0, 0.0)


def seed_state(
    *, dtype: torch.dtype = torch.float64, device=None, altitude: float = SEED_ALTITUDE_FT
) -> torch.Tensor:
    """Body state ``(13,)`` of the paper's s0 at ``altitude`` ft, heading north."""
    xw = torch.tensor((*SEED_S0, 0.0, altitude), dtype=dtype, device=device)
    return wind_to_body(xw)


__all__ = [
    "EVAL_TARGET_ALPHA",
    "HOLD_SECONDS",
    "PRO_SPIN_SURFACES",
    "SEED_ALTITUDE_FT",
    "SEED_S0",
    "seed_state",
]
