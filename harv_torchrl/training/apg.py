"""Analytic policy gradients through the differentiable env (``algo=apg``), SHAC-style.

Xu et al., *Accelerated Policy Learning with Parallel Differentiable Simulation* (ICLR 2022):
the actor is trained by back-propagating the shaped return of a short window of the batched env
through the plant, with a learned critic for everything after the window:

    L(theta) = -1/(H N) sum_i [ sum_{t<H} gamma^t r_t + gamma^H V(s_H) ]

(a truncated episode is bootstrapped with V of its last state, a terminated one is not; the
discount restarts at every reset). The critic is fit to TD(lambda) targets of the detached
window. What the chaotic plant needed (docs/training.md, "Analytic policy gradients"):

- **short windows** (``algo.apg.horizon``, 16 control steps = 1.6 s by default): the gradient
  norm of a spinning aircraft's return grows with the window;
- **the state detached between windows**, so no gradient crosses a window boundary;
- **the observation normalisation frozen** while a window is differentiated (``VecNormV2``
  updates its statistics in place, which autograd cannot differentiate through); it learns its
  statistics from ``norm_warmup_steps`` no-gradient steps first;
- **gradient clipping** to ``algo.max_grad_norm``, and non-finite gradients skipped (counted in
  ``apg/skipped``).

The same env, reward, logging, checkpoints and evaluations as PPO (:class:`~.trainer.Trainer`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives.value import TDLambdaEstimator

from .schema import validate_apg


class APG:
    """The SHAC loop over a :class:`~torchrl.envs.TransformedEnv` (reward transforms, frozen
    observation norm) with the trainer's actor and critic."""

    def __init__(self, env, actor, critic, algo: dict, obs_norm=None) -> None:
        self.env, self.actor, self.critic, self.obs_norm = env, actor, critic, obs_norm
        self.cfg = validate_apg(algo.get("apg"))
        self.gamma, self.max_grad_norm = float(algo["gamma"]), float(algo["max_grad_norm"])
        self.actor_opt = torch.optim.Adam(actor.parameters(), lr=float(algo["lr"]))
        self.critic_opt = torch.optim.Adam(critic.parameters(), lr=float(self.cfg["critic_lr"]))
        self.estimator = TDLambdaEstimator(
            gamma=self.gamma, lmbda=float(self.cfg["lmbda"]), value_network=critic
        )
        self.td = None
        self.skipped = 0

    def state_dict(self) -> dict:
        return {
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "skipped": self.skipped,
        }

    def load_state_dict(self, state: dict) -> None:
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.skipped = int(state.get("skipped", 0))

    def _start(self) -> None:
        self.td = self.env.reset()
        steps = int(self.cfg["norm_warmup_steps"])
        if self.obs_norm is not None:
            with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
                for _ in range(steps):
                    self.td = self.actor(self.td)
                    _, self.td = self.env.step_and_maybe_reset(self.td)
            self.obs_norm.freeze()

    def window(self, lr: float) -> tuple[int, dict[str, float], object]:
        """One differentiated window and its updates: ``(frames, stats, detached batch)``."""
        if self.td is None:
            self._start()
        H = int(self.cfg["horizon"])
        td = self.td.detach()
        n = td.batch_size[0]
        disc = torch.ones(n, 1, dtype=torch.float32, device=td.device)
        ret = torch.zeros(n, 1, dtype=torch.float32, device=td.device)
        traj = []
        t0 = time.perf_counter()
        with set_exploration_type(ExplorationType.RANDOM):
            for _ in range(H):
                td = self.actor(td)
                td, nxt = self.env.step_and_maybe_reset(td)
                r = td["next", "reward"].to(ret.dtype)
                ret = ret + disc * r
                disc = disc * self.gamma
                trunc = td["next", "truncated"]
                if bool(trunc.any()):
                    v = self.critic(td["next"].clone(False))["state_value"].to(ret.dtype)
                    ret = ret + torch.where(trunc, disc * v, torch.zeros_like(v))
                disc = torch.where(td["next", "done"], torch.ones_like(disc), disc)
                traj.append(td.detach())
                td = nxt
        v_end = self.critic(td.clone(False))["state_value"].to(ret.dtype)
        loss = -(ret + disc * v_end).mean() / H
        t_fwd = time.perf_counter()
        for group in self.actor_opt.param_groups:
            group["lr"] = lr
        self.actor_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.critic_opt.zero_grad(set_to_none=True)  # the tail value's gradient is not the
        # critic's objective
        gn = torch.nn.utils.clip_grad_norm_(self.actor.parameters(), self.max_grad_norm)
        if math.isfinite(float(gn)):
            self.actor_opt.step()
        else:
            self.skipped += 1
        t_bwd = time.perf_counter()
        batch = torch.stack(traj, 1)
        with torch.no_grad():
            self.estimator(batch)
        target = batch["value_target"]
        for _ in range(int(self.cfg["critic_epochs"])):
            pred = self.critic(batch.clone(False))["state_value"]
            closs = ((pred - target) ** 2).mean()
            self.critic_opt.zero_grad(set_to_none=True)
            closs.backward()
            torch.nn.utils.clip_grad_norm_(self.critic.parameters(), self.max_grad_norm)
            self.critic_opt.step()
        self.td = td.detach()
        stats = {
            "apg/actor_loss": float(loss.detach()),
            "apg/grad_norm": float(gn),
            "apg/critic_loss": float(closs.detach()),
            "apg/skipped": float(self.skipped),
            "apg/reward_mean": float(batch["next", "reward"].mean()),
            "time/forward_s": t_fwd - t0,
            "time/backward_s": t_bwd - t_fwd,
            "charts/lr": lr,
        }
        return batch.numel(), stats, batch

    def windows(
        self, total: int, lr: Callable[[], float], stop: Callable[[], bool]
    ) -> Iterator[tuple[int, dict[str, float], object]]:
        """Windows until ``total`` frames or ``stop()``."""
        done = 0
        while done < total and not stop():
            frames, stats, batch = self.window(lr())
            done += frames
            yield frames, stats, batch
