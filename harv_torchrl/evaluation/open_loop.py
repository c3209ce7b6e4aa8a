"""Open-loop replay for ``harv optimal``: the warm starts' applied surfaces resampled to the
optimiser's knots (:func:`knot_commands`), and the controller that flies such knot commands in
the evaluation env (:class:`OpenLoop`).
"""

from __future__ import annotations

import torch

from .simulate import Record


class OpenLoop:
    """A controller that replays commands ``(N, T, 3)`` rad, one row per aircraft, knot ``k``
    during ``[k, k + 1) * period`` (the last one held after ``T``)."""

    def __init__(self, commands: torch.Tensor, period: float):
        self.commands, self.control_period = commands, period

    def __call__(self, td):
        k = torch.round(td["time"].squeeze(-1).double() / self.control_period).long()
        k = k.clamp(0, self.commands.shape[1] - 1)
        rows = torch.arange(self.commands.shape[0])
        td["action"] = self.commands[rows, k].to(td["plant_state"].dtype)
        return td


def knot_commands(rec: Record, period: float, total: int) -> torch.Tensor:
    """Each aircraft's applied surfaces ``(N, total, 3)`` averaged over every knot of
    ``period`` s (sample ``k`` of a record holds what acted over the interval before it)."""
    dt = float(rec.t[1] - rec.t[0])
    per = max(round(period / dt), 1)
    s = rec.surfaces[:, 1:].double()  # what acted over [t_k, t_k+1)
    n = s.shape[1] // per
    s = s[:, : n * per].reshape(s.shape[0], n, per, 3).mean(2)
    if n < total:
        s = torch.cat((s, s[:, -1:].expand(-1, total - n, -1)), 1)
    return s[:, :total]


__all__ = ["OpenLoop", "knot_commands"]
