"""One PPO update from a collected batch: the behaviour log-probabilities rescored
(``algo.behaviour_log_prob``), GAE, then ``algo.epochs`` passes of ClipPPOLoss minibatches with
Adam and gradient clipping (plus the ``algo.smoothness`` regulariser on the policy,
:mod:`.smoothness`, and the ``algo.demos`` demonstration term, :mod:`.demo_loss`); returns the
iteration's ``reward/*``, ``train/*``, ``losses/*`` and ``charts/lr`` scalars. Also the
learning-rate schedule (``algo.lr_schedule``) and the loop of collected batches
(:func:`ppo_iterations`)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import torch
from torchrl.modules import set_recurrent_mode

from .builders import make_collector
from .stats import episode_stats, explained_variance

#: Gap (nats) between the collector's and the loss's log-probability of a frame beyond which
#: the frame counts as unscorable (``algo.behaviour_log_prob``).
UNSCORABLE_NATS: float = 1.0
#: Frames ``losses/unscorable_fraction`` is estimated on when the log-probabilities are kept.
_DIAGNOSTIC_FRAMES: int = 4096


def scheduled_lr(algo: dict, frames: int) -> float:
    """``algo.lr``, linearly down to zero at ``algo.total_frames`` with ``lr_schedule=linear``."""
    if algo["lr_schedule"] == "linear":
        return algo["lr"] * max(1.0 - frames / float(algo["total_frames"]), 0.0)
    return algo["lr"]


def ppo_iterations(env, actor, algo: dict, remaining: int, device: str, update: Callable):
    """PPO iterations: ``(frames, stats)`` per batch that a TorchRL collector gathers, the stats
    of ``update(batch)`` plus ``time/{collect,update}_s`` (the collector is shut down when the
    generator is closed)."""
    collector = make_collector(env, actor, algo, total_frames=remaining, device=device)
    try:
        t0 = time.perf_counter()
        for batch in collector:
            t1 = time.perf_counter()
            stats = update(batch)
            stats["time/collect_s"] = t1 - t0
            t0 = time.perf_counter()
            stats["time/update_s"] = t0 - t1
            yield batch.numel(), stats
            t0 = time.perf_counter()
    finally:
        collector.shutdown()


class PPOUpdate:
    """The update step of :class:`~.trainer.Trainer`: ``update(batch, lr=..., critic_only=...)``
    trains ``loss``'s actor and critic on one collected batch with ``optim``."""

    def __init__(
        self,
        actor,
        loss,
        gae,
        optim,
        algo: dict,
        *,
        recurrent: bool,
        smoothness=None,
        demos=None,
        obs_norm=None,
    ) -> None:
        self.actor, self.loss, self.gae, self.optim = actor, loss, gae, optim
        self.algo = algo
        self.recurrent = recurrent
        #: :class:`~.smoothness.Smoothness` added to the policy loss (``algo.smoothness``).
        self.smooth = smoothness if smoothness is not None and smoothness.active else None
        #: :class:`~.demo_loss.DemoLoss` (``algo.demos``) and the normaliser its pairs go through.
        self.demos = demos if demos is not None and demos.active else None
        self.obs_norm = obs_norm
        #: Fraction of the last rescored batch's frames over :data:`UNSCORABLE_NATS`.
        self.unscorable: float = float("nan")

    def rescore(self, batch) -> None:
        """The behaviour log-probabilities PPO's ratio divides by (``algo.behaviour_log_prob``).

        The collector stores the log-probability of the sampled pre-tanh value; the loss
        recomputes it from the action, inverting tanh. Where float32 tanh saturated (the mean
        far past the bound, as after a bang-bang teacher) the inversion lands near
        atanh(1 - eps) ~ 8.3, not on the sample, and the two differ by hundreds: those frames'
        ratios start near exp(-hundreds) (no gradient) and a few near exp(+hundreds) (a huge
        one). ``collected`` keeps the collector's values (TorchRL's default); ``rescored``
        recomputes them by the loss's path (``actor.get_dist(...).log_prob(action)``), so every
        ratio starts at 1; ``drop_unscorable`` also rescores, then frames whose two values
        differ by more than :data:`UNSCORABLE_NATS` get a ratio of exp(-50): no policy gradient
        (they still train the critic). ``net.loc_bound`` keeps samples where tanh inverts.
        Logs ``losses/unscorable_fraction`` (frames over that gap) in every mode; with
        ``collected``, which changes nothing, it is estimated on the first aircraft's rows
        (about 4,096 frames; scoring the whole 32,768-frame batch cost 68 ms, 3 % of an
        iteration on one CPU thread)."""
        key = self.loss.tensor_keys.sample_log_prob
        mode = self.algo.get("behaviour_log_prob", "collected")
        if mode == "collected":  # (N aircraft, T steps): whole rows, so recurrent actors work too
            batch = batch[: max(1, -(-_DIAGNOSTIC_FRAMES // batch.shape[-1]))]
        with set_recurrent_mode(self.recurrent):
            lp = self.actor.get_dist(batch).log_prob(batch["action"])
        old = batch.get(key)
        lp = lp.reshape(old.shape)
        unscorable = (lp - old).abs() > UNSCORABLE_NATS
        self.unscorable = float(unscorable.float().mean())
        if mode == "rescored":
            batch.set(key, lp)
        elif mode == "drop_unscorable":
            batch.set(key, torch.where(unscorable, lp + 50.0, lp))

    def update(
        self, batch, *, lr: float, critic_only: bool, demo_weight: float = 0.0
    ) -> dict[str, float]:
        """Rescore, GAE and the minibatch epochs at learning rate ``lr``; ``critic_only`` fits
        the critic alone (``algo.critic_warmup_iters`` after a teacher's warm start, so the
        first policy gradients do not follow random advantages away from the imitation);
        ``demo_weight`` is this iteration's weight of the demonstration term."""
        a = self.algo
        stats = episode_stats(batch)
        with torch.no_grad():
            self.rescore(batch)
            self.gae(batch)
        stats["losses/explained_variance"] = explained_variance(batch)
        stats["losses/unscorable_fraction"] = self.unscorable
        # Only what the loss reads: indexing all ~116 leaves of the batch per minibatch cost a
        # quarter of the update (14 ms of 56 ms per 4,096-frame minibatch on one CPU thread).
        keys = list(dict.fromkeys([*self.loss.in_keys, "advantage", "value_target"]))
        temporal = self.smooth is not None and self.smooth.temporal > 0
        if temporal:
            keys.append(("next", "observation"))
        data = batch.select(*keys, strict=False)
        # A recurrent actor learns from whole rows (one aircraft's frames_per_batch / num_envs
        # consecutive steps, truncated BPTT from the hidden state collected at the row's start);
        # an MLP from shuffled frames.
        flat = data if self.recurrent else data.reshape(-1)
        rows = max(1, int(a["minibatch_size"]) // data.shape[-1]) if self.recurrent else None
        for group in self.optim.param_groups:
            group["lr"] = lr
        sums: dict[str, float] = {}
        count = 0
        mb = rows if self.recurrent else int(a["minibatch_size"])
        stats["losses/critic_only"] = float(critic_only)
        for _ in range(int(a["epochs"])):
            for idx in torch.randperm(flat.shape[0], device=flat.device).split(mb):
                part = flat[idx]
                with set_recurrent_mode(self.recurrent):
                    out = self.loss(part)
                loss = out["loss_critic"]
                if not critic_only:
                    loss = loss + out["loss_objective"]
                    if "loss_entropy" in out.keys():
                        loss = loss + out["loss_entropy"]
                    if self.smooth is not None:
                        nxt = part["next", "observation"] if temporal else None
                        reg, parts = self.smooth.loss(part["observation"], nxt)
                        loss = loss + reg
                        for name, v in parts.items():
                            sums[name] = sums.get(name, 0.0) + v
                    if self.demos is not None and demo_weight > 0:
                        reg, parts = self.demos.loss(self.obs_norm, demo_weight)
                        loss = loss + reg
                        for name, v in parts.items():
                            sums[name] = sums.get(name, 0.0) + v
                self.optim.zero_grad(set_to_none=True)
                loss.backward()
                gn = torch.nn.utils.clip_grad_norm_(
                    self.loss.parameters(), float(a["max_grad_norm"])
                )
                self.optim.step()
                count += 1
                for key, name in (
                    ("loss_objective", "policy"),
                    ("loss_critic", "value"),
                    ("entropy", "entropy"),
                    ("kl_approx", "approx_kl"),
                    ("clip_fraction", "clipfrac"),
                ):
                    if key in out.keys():
                        sums[name] = sums.get(name, 0.0) + float(out[key].detach().mean())
                sums["grad_norm"] = sums.get("grad_norm", 0.0) + float(gn)
        stats.update({f"losses/{k}": v / count for k, v in sums.items()})
        stats["charts/lr"] = lr
        if not math.isfinite(stats.get("losses/value", 0.0)):
            raise FloatingPointError("value loss became non-finite; lower algo.lr")
        return stats
