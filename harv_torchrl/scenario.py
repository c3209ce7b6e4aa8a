"""The plant-rate simulator: the paper's seed spin scenario (``docs/MODEL.md`` section 5) at the
integration step, and the :class:`Trajectory` record. The scenario's constants live in
:mod:`harv_torchrl.envs.seed` and are re-exported here.

Controllers are the TensorDict modules of :mod:`harv_torchrl.controllers` (one interface for
this simulator, the env and the benchmark): at every step a controller reads a tensordict with
``"plant_state"``, ``"observation"`` (:data:`~harv_torchrl.dynamics.state.OBSERVATION`, the
target alpha_d, 0, 0), ``"surfaces"`` (the surfaces now applied) and ``"time"`` (s since the
handover), and writes ``"action"`` (surface commands, rad; saturated to the paper's limits).
The nominal airframe is flown, as the controllers assume without ``"params"``.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase

from .dynamics import (
    IDLE_THRUST_LBF,
    HarvParams,
    default_params,
    flight_outputs,
    plant_step,
    saturate,
    surface_bounds,
)
from .dynamics.state import OBSERVED, OUT, OUTPUTS
from .envs.seed import EVAL_TARGET_ALPHA, HOLD_SECONDS, PRO_SPIN_SURFACES, seed_state

DT: float = 0.01  # paper: 0.01 s integration step

#: A controller: a TensorDict module (``td -> td`` writing ``"action"``; module docstring).
Controller = Callable[[TensorDictBase], TensorDictBase]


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
    """A controller that holds constant surface deflections (rad):
    :class:`~harv_torchrl.controllers.FixedSurfaces`."""
    from .controllers.fixed import FixedSurfaces

    return FixedSurfaces(surfaces=tuple(surfaces))


def simulate(
    x0: torch.Tensor,
    controller: Controller,
    seconds: float,
    *,
    dt: float = DT,
    params: HarvParams | None = None,
    thrust: float = IDLE_THRUST_LBF,
    hold: float = 0.0,
    target: tuple[float, float, float] = (EVAL_TARGET_ALPHA, 0.0, 0.0),
    record_every: int = 1,
    stop_at_ground: bool = False,
    on_sample: Callable[[float, torch.Tensor, torch.Tensor], None] | None = None,
) -> Trajectory:
    """Integrate from body state ``x0`` (``(..., 13)``), pro-spin for ``hold`` s, then
    ``controller`` (a TensorDict module, module docstring) for ``seconds`` s, commanding at
    every ``dt`` step. ``target``: [alpha_d, beta_d, mu_d] in the controller's observation.
    ``stop_at_ground``: end at the first sample where every aircraft is below 0 ft.
    ``on_sample(t, outputs, controls)`` is called at *every* step (e.g. to stream it to disk),
    while the returned trajectory keeps every ``record_every``-th sample (and the last)."""
    dtype, dev = x0.dtype, x0.device
    params = params or default_params(dtype=dtype, device=dev)
    lo, hi = surface_bounds(dtype=dtype, device=dev)
    pro_spin = fixed(PRO_SPIN_SURFACES)
    batch = x0.shape[:-1]
    T = torch.full(batch + (1,), thrust, dtype=dtype, device=dev)
    goal = torch.tensor(target, dtype=dtype, device=dev).expand(*batch, 3).clone()
    surfaces = saturate(torch.tensor(PRO_SPIN_SURFACES, dtype=dtype, device=dev), lo, hi)
    surfaces = surfaces.expand(*batch, 3).clone()
    n = round((hold + seconds) / dt)
    x = x0
    ts, ys, us = [], [], []
    for k in range(n + 1):
        t = k * dt
        y = flight_outputs(x)
        td = TensorDict(
            {
                "plant_state": x,
                "observation": torch.cat((y[..., : len(OBSERVED)], goal), -1),
                "surfaces": surfaces,
                "time": torch.full(batch + (1,), t - hold, dtype=dtype, device=dev),
            },
            batch_size=batch,
        )
        law = pro_spin if t < hold - 1e-9 else controller
        surfaces = saturate(law(td)["action"][..., :3].to(dtype), lo, hi)
        u = torch.cat((surfaces, T), -1)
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
        torch.tensor(ts, dtype=dtype),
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
