"""A throttle for controllers that command surfaces only, in an env with ``throttle=True``.

``ThrottleProcedure(ctrl)`` appends the throttle of the spin recovery procedure to ``ctrl``'s
surfaces: idle while the aircraft is out of control (the F/A-18 procedure's "throttles idle"),
military power once it has recovered (the env's ``"recovered"`` latch: the recovered condition
held for its hold time), so that the pull-out can end in level flight instead of an idle glide.
It is the baseline a learned throttle is compared with.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase


class ThrottleProcedure(torch.nn.Module):
    """Surfaces from ``controller`` (``"action"`` (N, 3)), then a 4th column: 0 (idle) before the
    ``"recovered"`` latch, 1 (military power) after it."""

    def __init__(self, controller: torch.nn.Module) -> None:
        super().__init__()
        self.controller = controller
        self.control_period = getattr(controller, "control_period", None)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        td = self.controller(td)
        surfaces = td["action"][..., :3]
        power = td["recovered"].to(surfaces.dtype).reshape(*surfaces.shape[:-1], 1)
        td.set("action", torch.cat((surfaces, power), -1))
        return td
