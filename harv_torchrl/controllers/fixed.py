"""Reference controllers that ignore the state: fixed surfaces (pro-spin hold, neutral)."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from ..envs.seed import PRO_SPIN_SURFACES


class FixedSurfaces(torch.nn.Module):
    """Writes the constant ``"action"`` ``surfaces`` (rad, [de, da, dr]) for every aircraft."""

    def __init__(self, *, surfaces: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        super().__init__()
        self.register_buffer("surfaces", torch.tensor(surfaces, dtype=torch.float64))

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        obs = td["observation"]
        u = self.surfaces.to(dtype=obs.dtype, device=obs.device)
        td.set("action", u.expand(*obs.shape[:-1], 3).clone())
        return td


def neutral() -> FixedSurfaces:
    """All surfaces neutral (0 rad)."""
    return FixedSurfaces(surfaces=(0.0, 0.0, 0.0))


def pro_spin() -> FixedSurfaces:
    """Keep holding the pro-spin controls of the hold (stabilator -25 deg)."""
    return FixedSurfaces(surfaces=PRO_SPIN_SURFACES)
