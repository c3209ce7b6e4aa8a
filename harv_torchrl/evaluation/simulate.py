"""Closed-loop simulation of any controller in a :class:`HarvSpinEnv`, recording what the metrics
and figures need (not whole tensordicts: a 1,000-aircraft, 90 s run stays ~100 MB).

The flight is the package's one flight loop (:func:`harv_torchrl.envs.flight.fly`, on the
single-aircraft fast path for one aircraft): it steps the env with the policy's action and never
resets. An aircraft whose episode ended (ground, envelope) is marked dead from the next sample
on and its later samples are masked out (``alive``), the others fly on. It stops at ``seconds``
or, with ``stop_when_settled``, once every aircraft has either ended or latched the env's
``recovered`` flag.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ..dynamics.state import OUTPUTS
from ..envs import HarvSpinEnv
from ..envs.flight import Policy, fly, single_aircraft, use_fast
from ..scenario import Trajectory
from .metrics import normal_load_factor, trajectory_metrics

__all__ = ["Policy", "Record", "simulate", "single_aircraft"]


@dataclass
class Record:
    """Time histories of N aircraft: ``t`` ``(T,)`` s since handover, ``outputs`` ``(N, T, 13)``,
    ``surfaces`` ``(N, T, 3)`` rad (applied), ``load_factor`` ``(N, T)`` g, ``alive`` ``(N, T)``,
    ``target`` ``(N, 3)`` rad, ``initial`` ``(N, 13)`` outputs at handover, ``thrust`` ``(N, T)``
    lbf (constant unless the env has the throttle option),
    the env's own bookkeeping at the end, ``env_time_to_recover`` and ``env_altitude_lost``
    ``(N,)`` (-1 if not recovered), for cross-checks, and ``end_reason`` ``(N,)`` int64, the
    :class:`~harv_torchrl.envs.terms.Termination` code of the step that ended each episode
    (0 if it never ended)."""

    t: torch.Tensor
    outputs: torch.Tensor
    surfaces: torch.Tensor
    load_factor: torch.Tensor
    alive: torch.Tensor
    target: torch.Tensor
    initial: torch.Tensor
    thrust: torch.Tensor
    env_time_to_recover: torch.Tensor
    env_altitude_lost: torch.Tensor
    end_reason: torch.Tensor

    def metrics(self) -> dict[str, torch.Tensor]:
        """:func:`trajectory_metrics` of every aircraft, ``(N,)`` tensors."""
        return trajectory_metrics(
            self.t,
            self.outputs,
            self.surfaces,
            self.target,
            alive=self.alive,
            load_factor=self.load_factor,
        )

    def trajectory(self, i: int = 0, *, handover: float = 30.0) -> Trajectory:
        """Aircraft ``i`` (alive samples) as a :class:`Trajectory` with the hold's time offset."""
        n = int(self.alive[i].sum())
        thrust = self.thrust[i, :n].unsqueeze(-1)
        return Trajectory(
            (self.t[:n] + handover).double(),
            self.outputs[i, :n].double(),
            torch.cat((self.surfaces[i, :n], thrust), -1).double(),
            handover=handover,
        )


def _sample(td: TensorDictBase, env: HarvSpinEnv, load_factor: bool = True):
    """Outputs, surfaces, load factor (or, with ``load_factor=False``, the body state to take
    it from later, in one call) and thrust of a sample."""
    y = torch.cat([td["flight", k] for k in OUTPUTS], -1)
    nz = td["plant_state"]
    if load_factor:
        nz = normal_load_factor(nz, td["surfaces"], env.plant_params(td["params"]))
    return y, td["surfaces"], nz, env.thrust_lbf(td).squeeze(-1)


def simulate(
    env: HarvSpinEnv,
    policy: Policy,
    *,
    seconds: float | None = None,
    stop_when_settled: bool = False,
    progress: bool = False,
    desc: str = "",
    fast: bool | None = None,
) -> Record:
    """Reset ``env`` and fly ``policy`` for ``seconds`` (default ``env.max_seconds``).

    ``fast`` (default: where :func:`single_aircraft` allows it) flies one aircraft on the
    compiled scalar plant instead of ``env.step``: the same physics in float64 (a test holds
    the two to 1e-6 over a 30 s closed-loop flight), 20-40x faster for one aircraft
    (``env.step`` at N = 1 is about 28 ms a control period in eager torch)."""
    seconds = env.max_seconds if seconds is None else seconds
    steps = round(seconds / env.control_period)
    fast = use_fast(env, fast)
    ys, us, nzs, alives, ts, fs = [], [], [], [], [], []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, desc=desc or "simulate", unit="step", leave=False)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for k, td in fly(env, policy, steps, fast=fast):
            if k == 0:
                alive = torch.ones(env.num_envs, dtype=torch.bool, device=env.device)
                seen = alive.clone()  # rows whose current sample was reached while still flying
                end_reason = torch.zeros(env.num_envs, dtype=torch.int64, device=env.device)
                target = td["target"].clone()
                initial = torch.cat([td["flight", name] for name in OUTPUTS], -1)
            else:
                seen = alive.clone()
                reason = td["termination_reason"].squeeze(-1)
                ended = alive & td["done"].squeeze(-1) & (reason != 0)
                end_reason = torch.where(ended, reason, end_reason)
                alive = alive & ~td["done"].squeeze(-1)
            y, u, nz, f = _sample(td, env, not fast)
            ys.append(y), us.append(u), nzs.append(nz), alives.append(seen), fs.append(f)
            ts.append(k * env.control_period)
            if k > 0 and stop_when_settled and ((~alive) | td["recovered"].squeeze(-1)).all():
                break
            if bar is not None and k < steps:
                bar.update(1)
    if bar is not None:
        bar.close()
    load_factor = torch.stack(nzs, 1)
    if fast:  # one call over the flight, not ~1.5 ms a sample at N = 1
        load_factor = normal_load_factor(
            load_factor, torch.stack(us, 1), env.plant_params(td["params"])
        )
    # A row that ended keeps the sample on which it ended (``seen``), so ground impact appears
    # in the figures; everything after it is masked.
    return Record(
        torch.tensor(ts, dtype=torch.float64),
        torch.stack(ys, 1),
        torch.stack(us, 1),
        load_factor,
        torch.stack(alives, 1),
        target,
        initial,
        torch.stack(fs, 1),
        td["time_to_recover"].squeeze(-1),
        td["altitude_lost"].squeeze(-1),
        end_reason,
    )
