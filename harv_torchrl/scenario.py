"""The plant-rate simulator: the paper's seed spin scenario (``docs/MODEL.md`` section 5) at the
integration step, and the :class:`Trajectory` record. The scenario's constants live in
:mod:`harv_torchrl.envs.seed` and are re-exported here.

Controllers are the TensorDict modules of :mod:`harv_torchrl.controllers` (one interface for
this simulator, the env and the benchmark): at every step a controller reads a tensordict with
``"plant_state"``, ``"observation"`` (:data:`~harv_torchrl.dynamics.state.OBSERVATION`, the
target alpha_d, 0, 0), ``"surfaces"`` (the surfaces now applied) and ``"time"`` (s since the
handover), and writes ``"action"`` (surface commands, rad; saturated to the paper's limits).
The nominal airframe is flown, as the controllers assume without ``"params"``.

The flight is the package's one flight loop (:func:`harv_torchrl.envs.flight.fly`): a
:class:`~harv_torchrl.envs.HarvSpinEnv` of the given states with a control period of one
integration step, ideal actuators, constant thrust and no envelope (nothing ends the flight but
``seconds`` or ``stop_at_ground``), on the single-aircraft fast path for one aircraft.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase

from .dynamics import (
    IDLE_THRUST_LBF,
    MILITARY_THRUST_LBF,
    HarvParams,
    saturate,
    surface_bounds,
)
from .dynamics.state import OBSERVED, OUT, OUTPUTS
from .envs.flight import fly
from .envs.seed import EVAL_TARGET_ALPHA, HOLD_SECONDS, PRO_SPIN_SURFACES, seed_state
from .envs.spin_env import HarvSpinEnv
from .envs.terms import Envelope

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


#: No envelope: the simulator flies wherever the plant goes (a non-finite state stays at the
#: last finite one, as in the env).
_OPEN = Envelope(
    alpha_min=-math.inf, alpha_max=math.inf, v_min=-math.inf, v_max=math.inf, h_min=-math.inf
)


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
    lo, hi = surface_bounds(dtype=dtype, device=dev)
    pro_spin = fixed(PRO_SPIN_SURFACES)
    batch = x0.shape[:-1]
    n_air = batch.numel()
    start = saturate(torch.tensor(PRO_SPIN_SURFACES, dtype=dtype, device=dev), lo, hi)
    n = round((hold + seconds) / dt)
    env = HarvSpinEnv(
        num_envs=n_air,
        reset_mode="states",
        initial_states=x0.reshape(n_air, 13),
        initial_surfaces=start.expand(n_air, 3).clone(),
        control_period=dt,
        dt=dt,
        target_alpha=target[0],
        max_seconds=min(max(n * dt, dt), 3_600.0),  # the env's flags only; the flight goes on
        thrust=thrust,
        max_thrust=max(thrust, MILITARY_THRUST_LBF),  # no throttle: only the check reads it
        envelope=_OPEN,
        validate_actions=False,
        params=params,
        dtype=dtype,
        device=dev,
        seed=0,
    )
    goal = torch.tensor(target, dtype=dtype, device=dev).expand(n_air, 3)
    T = torch.full((n_air, 1), thrust, dtype=dtype, device=dev)

    def law(td: TensorDictBase) -> TensorDictBase:
        # the controller's inputs, as this simulator has always given them: time since the
        # handover, the observation with the given target, the nominal airframe
        t = round(float(td["time"].reshape(-1)[0]) / dt) * dt
        view = TensorDict(
            {
                "plant_state": td["plant_state"],
                "observation": torch.cat((td["observation"][..., : len(OBSERVED)], goal), -1),
                "surfaces": td["surfaces"],
                "time": torch.full((n_air, 1), t - hold, dtype=dtype, device=dev),
            },
            batch_size=(n_air,),
        )
        ctrl = pro_spin if t < hold - 1e-9 else controller
        td["action"] = saturate(ctrl(view)["action"][..., :3].to(dtype), lo, hi)
        return td

    ts, ys, us = [], [], []
    with torch.no_grad():
        for k, td in fly(env, law, n, act_last=True):
            t = k * dt
            y = torch.cat([td["flight", name] for name in OUTPUTS], -1).reshape(*batch, 13)
            u = torch.cat((td["action"], T), -1).reshape(*batch, 4)
            grounded = stop_at_ground and bool((y[..., OUT["h"]] < 0).all())
            if on_sample is not None:
                on_sample(t, y, u)
            if k % record_every == 0 or grounded or k == n:
                ts.append(t)
                ys.append(y)
                us.append(u)
            if grounded:
                break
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
