"""Best-known recovery: trajectory optimisation through the differentiable plant.

For an initial body state ``x0`` the problem is the surface history that loses the least altitude
before the recovered condition (:class:`~harv_torchrl.envs.terms.RecoveryCriteria`) holds for its
hold time. Single shooting with a smooth parameterisation:

- the commands are piecewise constant over knots of ``period`` seconds (the RL policy's control
  period), ``u = mid + half * tanh(z)``, so every iterate is inside the surface limits
  (ideal actuators, idle thrust: the evaluation's nominal plant);
- the plant is integrated by RK4, ``substeps`` steps a knot (coarser than the env's 0.01 s; the
  caller re-flies the result in the env, and only that re-flight counts);
- the first-passage time is not differentiable, so each problem fixes the recovery knot ``K`` and
  minimises ``(h0 - h_K) / 1000 ft + penalty * (violation + envelope)``: ``violation`` sums, over
  knots ``K .. K + hold``, the squared excess of each normalised recovery error (``|omega| /
  0.17``, ``|alpha - alpha_d| / 2 deg``, ...) over ``margin`` (< 1, a safety margin for the
  re-flight); ``envelope`` keeps alpha and airspeed inside the data until then. Many ``K`` and
  restarts of one aircraft are rows of one batch (:func:`optimise`); the caller keeps the best
  row that its re-flight verifies;
- Adam on ``z``, the gradient normalised per row (a spinning aircraft's sensitivities span
  decades between rows), the penalty raised geometrically over the iterations.

A local optimum of a non-convex problem: the result bounds the true optimum from above ("best
known"), and warm starts from controllers' histories (:func:`compress`) only make it tighter.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import torch

from ..dynamics import IDLE_THRUST_LBF, HarvParams, default_params
from ..dynamics.actuators import surface_bounds
from ..dynamics.compile import LazyCompiled
from ..dynamics.frames import flight_outputs
from ..dynamics.integrators import integrate
from ..dynamics.state import OUTPUTS
from ..envs.terms import Envelope, RecoveryCriteria, recovery_errors

_I = {k: i for i, k in enumerate(OUTPUTS)}


@dataclass(frozen=True)
class OptimalConfig:
    """Knobs of :func:`optimise` (defaults: what the bound in docs/evaluation.md used)."""

    period: float = 0.1  # s, knot spacing of the piecewise-constant commands
    substeps: int = 1  # RK4 steps a knot (0.1 s); the re-flight uses the env's 0.01 s
    iterations: int = 200
    lr: float = 0.03  # Adam, in tanh space
    ratchet_every: int = 10  # a row that meets the condition moves its recovery knot one
    # earlier (its history time-compressed) after this many iterations at the old one; 0: fixed
    margin: float = 0.5  # aim within this share of each recovery tolerance
    penalty: float = 1.0  # initial penalty weight, raised to penalty * growth over the run
    growth: float = 100.0
    grad_clip: float = 1.0  # per-row gradient norm cap (rows are independent problems)
    envelope_margin_deg: float = 3.0  # keep alpha this far inside the data's [-14, 90] deg

    def __post_init__(self):
        for name in ("period", "lr", "penalty", "growth", "grad_clip"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.substeps < 1 or self.iterations < 0 or self.ratchet_every < 0:
            raise ValueError(
                f"substeps must be >= 1, iterations and ratchet_every >= 0, got "
                f"{self.substeps}, {self.iterations}, {self.ratchet_every}"
            )
        if not 0 < self.margin <= 1:
            raise ValueError(f"margin must be in (0, 1], got {self.margin}")


@dataclass
class OptimalResult:
    """Per row: ``z`` ``(B, T, 3)`` of the best verified-in-model iterate (the last iterate where
    none was), ``altitude_lost_ft`` ``(B,)`` in the model at knot ``K`` (NaN where the model never
    met the condition), ``recovered`` ``(B,)``, ``knot`` ``(B,)`` the recovery knot of that
    iterate, ``loss`` ``(iterations + 1, B)`` history, ``snapshots`` the commands ``(B, T, 3)``
    each row would return had the run stopped at each of ``optimise``'s ``snapshot_at``
    iterations."""

    z: torch.Tensor
    commands: torch.Tensor
    altitude_lost_ft: torch.Tensor
    recovered: torch.Tensor
    knot: torch.Tensor
    loss: torch.Tensor
    snapshots: list[torch.Tensor] = field(default_factory=list)


def surface_box(dtype=torch.float64, device=None) -> tuple[torch.Tensor, torch.Tensor]:
    """``(mid, half)`` of the surface limits, ``(3,)`` rad."""
    lo, hi = surface_bounds(dtype, device)
    return (hi + lo) / 2, (hi - lo) / 2


def to_commands(z: torch.Tensor) -> torch.Tensor:
    """Surface commands (rad) of parameters ``z`` (any shape ``(..., 3)``)."""
    mid, half = surface_box(z.dtype, z.device)
    return mid + half * torch.tanh(z)


def from_commands(u: torch.Tensor, *, edge: float = 0.995) -> torch.Tensor:
    """The ``z`` of commands ``u`` (clipped just inside the limits so atanh is finite)."""
    mid, half = surface_box(u.dtype, u.device)
    return torch.atanh(((u - mid) / half).clamp(-edge, edge))


def compress_index(k_from: int, k_to: int, total: int, length: int) -> torch.Tensor:
    """The knot indices of :func:`compress` ``(total,)``."""
    j = torch.arange(total)
    head = torch.round(j.to(torch.float64) * k_from / max(k_to, 1)).long()
    return torch.where(j < k_to, head, k_from + (j - k_to)).clamp(0, length - 1)


def compress(commands: torch.Tensor, k_from: int, k_to: int, total: int) -> torch.Tensor:
    """A warm start for recovering at knot ``k_to`` from a history ``(T, 3)`` that recovered at
    ``k_from``: its first ``k_from`` knots time-scaled onto ``k_to``, then its tail from
    ``k_from`` on; ``total`` knots (the last command repeated)."""
    idx = compress_index(k_from, k_to, total, commands.shape[0])
    return commands[idx.to(commands.device)]


def make_step(
    params: HarvParams, period: float, substeps: int, *, compile: bool = False
) -> Callable[[torch.Tensor, torch.Tensor], torch.Tensor]:
    """``step(x, u) -> x'``: one knot of ``substeps`` RK4 steps with commands ``u`` ``(B, 3)``
    held at idle thrust; ``compile`` wraps it in ``torch.compile`` (eager if that fails)."""
    dt = period / substeps

    def step(x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        thrust = torch.full_like(u[..., :1], IDLE_THRUST_LBF)
        return integrate(x, torch.cat((u, thrust), -1), params, dt, substeps)

    return LazyCompiled(step, what="the optimiser's step") if compile else step


def rollout(x0: torch.Tensor, commands: torch.Tensor, step) -> torch.Tensor:
    """Outputs ``(B, T + 1, 13)`` at every knot (sample 0 is ``x0``) of commands ``(B, T, 3)``."""
    x, ys = x0, [flight_outputs(x0)]
    for k in range(commands.shape[1]):
        x = step(x, commands[:, k])
        ys.append(flight_outputs(x))
    return torch.stack(ys, 1)


def objective(
    y: torch.Tensor,
    target: torch.Tensor,
    K: torch.Tensor,
    hold: int,
    penalty: float,
    cfg: OptimalConfig,
    *,
    criteria: RecoveryCriteria = RecoveryCriteria(),
    envelope: Envelope = Envelope(),
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per row ``(loss, altitude lost ft at K, met)``; ``met``: the condition (at margin 1) at
    every knot ``K .. K + hold`` and alpha and V inside the envelope up to there."""
    T = y.shape[1]
    k = torch.arange(T, device=y.device)
    window = (k >= K[:, None]) & (k <= K[:, None] + hold)
    upto = k <= K[:, None] + hold
    h = y[..., _I["h"]]
    lost = h[:, 0] - h.gather(1, K[:, None]).squeeze(1)
    err = recovery_errors(y, target, criteria)
    viol = (torch.relu(err - cfg.margin) ** 2).sum(-1)
    pad = math.radians(cfg.envelope_margin_deg)
    alpha, V = y[..., _I["alpha"]], y[..., _I["V"]]
    out = (
        torch.relu((alpha - (envelope.alpha_max - pad)) / math.radians(1.0)) ** 2
        + torch.relu(((envelope.alpha_min + pad) - alpha) / math.radians(1.0)) ** 2
        + torch.relu((envelope.v_min + 40.0 - V) / 10.0) ** 2
    )
    violation = torch.where(window, viol, 0.0).sum(1) + torch.where(upto, out, 0.0).sum(1)
    met = torch.where(window, (err < 1.0).all(-1), True).all(1) & torch.where(
        upto,
        (alpha < envelope.alpha_max) & (alpha > envelope.alpha_min) & (V > envelope.v_min),
        True,
    ).all(1)
    return lost / 1000.0 + penalty * violation, lost, met


def _ratchet(
    z: torch.Tensor,
    opt: torch.optim.Adam,
    K: torch.Tensor,
    last: torch.Tensor,
    move: torch.Tensor,
    it: int,
) -> None:
    """Move the recovery knot of rows ``move`` one earlier, in place (see :func:`optimise`)."""
    state = opt.state.get(z, {})
    with torch.no_grad():
        for b in move.nonzero().flatten().tolist():
            k = int(K[b])
            idx = compress_index(k, k - 1, z.shape[1], z.shape[1]).to(z.device)
            z[b] = z[b, idx]
            for name in ("exp_avg", "exp_avg_sq"):
                if name in state:
                    state[name][b] = state[name][b, idx]
    K[move] -= 1
    last[move] = it


def optimise(
    x0: torch.Tensor,
    target: torch.Tensor,
    z0: torch.Tensor,
    K: torch.Tensor,
    cfg: OptimalConfig = OptimalConfig(),
    *,
    params: HarvParams | None = None,
    step=None,
    criteria: RecoveryCriteria = RecoveryCriteria(),
    callback: Callable[..., None] | None = None,
    snapshot_at: tuple[int, ...] = (),
) -> OptimalResult:
    """Minimise the altitude lost before the held recovered condition, one problem per row.

    ``x0`` ``(B, 13)`` body states, ``target`` ``(B, 3)`` [alpha_d, beta_d, mu_d], ``z0``
    ``(B, T, 3)`` initial parameters (:func:`from_commands` of a guess), ``K`` ``(B,)`` the
    recovery knot of each row, ``T >= K + hold`` knots. Everything float64. With
    ``cfg.ratchet_every`` a row that meets the condition moves its knot one earlier (its
    parameters and Adam moments time-compressed) after that many iterations at the old one: a
    row that starts feasible stays near feasibility while it recovers ever earlier.
    ``callback(iteration, loss, met, best)`` is called after every forward pass. At each
    iteration in ``snapshot_at`` the commands the run would return if it stopped there are kept
    (``OptimalResult.snapshots``), so a caller can verify how the bound converges."""
    if z0.dim() != 3 or z0.shape[0] != x0.shape[0] or z0.shape[2] != 3:
        raise ValueError(f"z0 must be (B, T, 3) with B = {x0.shape[0]}, got {tuple(z0.shape)}")
    hold = round(criteria.hold_s / cfg.period)
    if int(K.min()) < 1 or int(K.max()) + hold > z0.shape[1]:
        raise ValueError(
            f"recovery knots must be in [1, T - hold] = [1, {z0.shape[1] - hold}], "
            f"got {int(K.min())}..{int(K.max())}"
        )
    params = default_params(dtype=x0.dtype, device=x0.device) if params is None else params
    step = make_step(params, cfg.period, cfg.substeps) if step is None else step
    z = z0.detach().clone().requires_grad_(True)
    K = K.clone()
    last, best_K = torch.zeros_like(K), K.clone()
    opt = torch.optim.Adam([z], lr=cfg.lr)
    best_z = z0.detach().clone()
    best = torch.full((x0.shape[0],), math.inf, dtype=x0.dtype, device=x0.device)
    history, snaps = [], []
    for it in range(cfg.iterations + 1):
        penalty = cfg.penalty * cfg.growth ** (it / max(cfg.iterations, 1))
        y = rollout(x0, to_commands(z), step)
        loss, lost, met = objective(y, target, K, hold, penalty, cfg, criteria=criteria)
        with torch.no_grad():
            history.append(loss.detach().clone())
            better = met & (lost < best)
            best = torch.where(better, lost.detach(), best)
            best_z[better] = z.detach()[better]
            best_K = torch.where(better, K, best_K)
            if callback is not None:
                callback(it, loss.detach(), met, best)
            if it in snapshot_at:
                snaps.append(
                    to_commands(torch.where(torch.isfinite(best)[:, None, None], best_z, z))
                )
        if it == cfg.iterations:
            break
        opt.zero_grad(set_to_none=True)
        loss.sum().backward()
        with torch.no_grad():
            g = z.grad.nan_to_num(0.0, 0.0, 0.0)
            norm = g.flatten(1).norm(dim=1).clamp_min(1e-12)
            z.grad = g * (cfg.grad_clip / norm).clamp(max=1.0)[:, None, None]
        opt.step()
        if cfg.ratchet_every:
            _ratchet(z, opt, K, last, met & (it - last >= cfg.ratchet_every) & (K > 1), it)
    found = torch.isfinite(best)
    best_z[~found] = z.detach()[~found]
    return OptimalResult(
        best_z,
        to_commands(best_z),
        torch.where(found, best, math.nan),
        found,
        torch.where(found, best_K, K),
        torch.stack(history),
        snaps,
    )
