"""``pare_smc``: the manual spin procedure while the aircraft spins, the sliding-mode controller
otherwise.

Per aircraft and per step: PARE (:class:`~.pare.PareController`) while the body rotation rate
|omega| exceeds ``omega_spin`` (1 rad/s, the rate that defines a *developed* spin in the
benchmark's ``SPINS`` scenario), the SMC (:class:`~.sliding_mode.SlidingModeController`)
below it. The SMC arrests a developed flat spin with aileron with the spin and full rudder, and
loses 4,528 ft on the seed spin; PARE's neutral aileron and forward stick recover that spin in 4,022
ft but fail most departures on perturbed airframes (docs/experiments.md, "The generalist").
Switching on the rate keeps each where it is good. Stateless, so it batches and serves as a DAgger
teacher (``algo.teacher.name=pare_smc``).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from ..dynamics.state import OBS
from .pare import PareController
from .sliding_mode import SlidingModeController


class SpinSwitchController(torch.nn.Module):
    """PARE above ``omega_spin`` rad/s of body rotation, the SMC below (module docstring).
    ``pare`` and ``smc`` are keyword dicts for the two controllers."""

    def __init__(
        self, *, omega_spin: float = 1.0, pare: dict | None = None, smc: dict | None = None
    ) -> None:
        super().__init__()
        if not omega_spin > 0:
            raise ValueError(
                f"SpinSwitchController: omega_spin must be > 0 rad/s, got {omega_spin}"
            )
        self.omega_spin = float(omega_spin)
        self.pare = PareController(**(pare or {}))
        self.smc = SlidingModeController(**(smc or {}))

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        obs = td["observation"]
        rates = obs[:, [OBS["p"], OBS["q"], OBS["r"]]]
        spinning = rates.norm(dim=-1, keepdim=True) > self.omega_spin
        spin = self.pare(td.clone(False))["action"]
        other = self.smc(td.clone(False))["action"]
        td.set("action", torch.where(spinning, spin, other))
        return td
