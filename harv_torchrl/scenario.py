"""Open-loop simulation of the paper's seed spin scenario (``docs/MODEL.md`` section 5) and the
:class:`Trajectory` record. The scenario's constants live in :mod:`harv_torchrl.envs.seed` and are
re-exported here.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch

from .dynamics import (
    IDLE_THRUST_LBF,
    HarvParams,
    default_params,
    flight_outputs,
    plant_step,
    saturate,
    surface_bounds,
)
from .dynamics.state import OUT, OUTPUTS
from .envs.seed import HOLD_SECONDS, PRO_SPIN_SURFACES, seed_state

DT: float = 0.01  # paper: 0.01 s integration step

#: ``controller(t, x) -> surfaces (..., 3)`` in rad, with t the time since the start (s).
Controller = Callable[[float, torch.Tensor], torch.Tensor]


@dataclass
class Trajectory:
    """A simulated time history: times ``(T,)`` s, outputs ``(T, ..., 13)``, controls
    ``(T, ..., 4)`` (surfaces rad, thrust lbf), and the handover time (s) if any."""

    t: torch.Tensor
    outputs: torch.Tensor
    controls: torch.Tensor
    handover: float | None = None

    def column(self, name: str) -> torch.Tensor:
        """One output (``OUTPUTS``) or control (de, da, dr, T) as ``(T, ...)``."""
        if name in OUTPUTS:
            return self.outputs[..., OUTPUTS.index(name)]
        controls = ("de", "da", "dr", "T")
        if name in controls:
            return self.controls[..., controls.index(name)]
        raise KeyError(f"unknown column {name!r}; choose from {OUTPUTS + controls}")

    CSV_HEADER = ("t_s", *OUTPUTS, "de", "da", "dr", "T")

    def to_csv(self, path: str | Path) -> Path:
        """Write one row per time step (single-aircraft trajectories)."""
        if self.outputs.dim() != 2:
            raise ValueError("to_csv writes one aircraft; index the batch first")
        path = Path(path)
        header = list(self.CSV_HEADER)
        rows = torch.cat((self.t[:, None], self.outputs, self.controls), -1).tolist()
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            w.writerows(rows)
        return path


def fixed(surfaces: tuple[float, float, float]) -> Controller:
    """A controller that holds constant surface deflections (rad)."""

    def control(t: float, x: torch.Tensor) -> torch.Tensor:
        return torch.tensor(surfaces, dtype=x.dtype, device=x.device).expand(*x.shape[:-1], 3)

    return control


def simulate(
    x0: torch.Tensor,
    controller: Controller,
    seconds: float,
    *,
    dt: float = DT,
    params: HarvParams | None = None,
    thrust: float = IDLE_THRUST_LBF,
    hold: float = 0.0,
    record_every: int = 1,
    stop_at_ground: bool = False,
    on_sample: Callable[[float, torch.Tensor, torch.Tensor], None] | None = None,
) -> Trajectory:
    """Integrate from body state ``x0`` (``(..., 13)``), pro-spin for ``hold`` s, then
    ``controller`` for ``seconds`` s. Surface commands are saturated to the paper's limits.
    ``stop_at_ground``: end at the first sample where every aircraft is below 0 ft.
    ``on_sample(t, outputs, controls)`` is called at *every* step (e.g. to stream it to disk),
    while the returned trajectory keeps every ``record_every``-th sample (and the last)."""
    params = params or default_params(dtype=x0.dtype, device=x0.device)
    lo, hi = surface_bounds(dtype=x0.dtype, device=x0.device)
    pro_spin = fixed(PRO_SPIN_SURFACES)
    T = torch.full(x0.shape[:-1] + (1,), thrust, dtype=x0.dtype, device=x0.device)
    n = round((hold + seconds) / dt)
    x = x0
    ts, ys, us = [], [], []
    for k in range(n + 1):
        t = k * dt
        surfaces = pro_spin(t, x) if t < hold - 1e-9 else controller(t, x)
        u = torch.cat((saturate(surfaces, lo, hi), T), -1)
        if k % record_every == 0 or stop_at_ground or on_sample is not None:
            y = flight_outputs(x)
            grounded = stop_at_ground and bool((y[..., OUT["h"]] < 0).all())
            if on_sample is not None:
                on_sample(t, y, u)
            if k % record_every == 0 or grounded or k == n:
                ts.append(t)
                ys.append(y)
                us.append(u)
            if grounded:
                break
        if k < n:
            x = plant_step(x, u, params, dt)
    return Trajectory(
        torch.tensor(ts, dtype=x0.dtype),
        torch.stack(ys),
        torch.stack(us),
        handover=hold if hold > 0 else None,
    )


def seed_scenario(
    controller: Controller,
    seconds: float,
    *,
    hold: float = HOLD_SECONDS,
    dt: float = DT,
    dtype: torch.dtype = torch.float64,
    record_every: int = 1,
    stop_at_ground: bool = False,
    on_sample=None,
) -> Trajectory:
    """The paper's scenario: s0 at 15,000 ft, ``hold`` s pro-spin, then ``controller``."""
    return simulate(
        seed_state(dtype=dtype),
        controller,
        seconds,
        dt=dt,
        hold=hold,
        record_every=record_every,
        stop_at_ground=stop_at_ground,
        on_sample=on_sample,
    )
