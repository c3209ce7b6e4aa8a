"""Temporally correlated exploration for PPO (``algo.exploration``): colored noise in place of
the TanhNormal's independent draws.

PPO explores with a fresh Gaussian draw every control period; at 0.1 s a period, white noise
averages out within a fraction of a second, so a trial manoeuvre held for seconds (pushing the
stick to unload, holding a roll) is almost never tried. Colored noise keeps the policy's
distribution per step and correlates the draws in time: the pre-tanh action of aircraft ``i``
at step ``t`` of its episode is ``loc_t + scale_t * eps[i, :, t]``, with each ``eps[i, j, :]``
a Gaussian sequence whose power spectrum falls as ``1 / f**color`` (0 white, 1 pink, 2 red),
scaled so that every ``eps[i, j, t]`` is exactly N(0, 1). The action's log-probability is the
TanhNormal's own density of that pre-tanh value, scored without inverting the tanh (as
:meth:`torchrl.modules.TanhNormal.sample_and_log_prob`), so PPO's ratio is unchanged in form.
After Eberhard et al., "Pink noise is all you need: colored noise exploration in deep
reinforcement learning" (ICLR 2023), and Hollenstein, Martius & Piater, "Colored noise in PPO:
improved exploration and performance through correlated action sampling" (AAAI 2024), who found
a color of 0.5 best for PPO on average, and more correlated noise better with more parallel
environments.

The sequences are drawn per aircraft and action in blocks of ``horizon`` control periods
(frequencies down to ``1 / horizon`` periods; the lowest is the block's constant offset): a
block starts at each episode's first step and again every ``horizon`` steps of it (read from
the env's ``step_count``, TorchRL's ``StepCounter``). The draws come from a generator of their
own, seeded by the run's seed, so a run is reproducible and ``color`` 0 leaves the actor's own
sampling (and its random stream) untouched.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from tensordict.nn import TensorDictModuleBase
from torch.distributions.utils import _sum_rightmost
from torchrl.envs.utils import ExplorationType, exploration_type

from ..checks import ConfigError
from .schema import validate_exploration

#: Offset of the noise generator's seed from the run's: a stream of its own, so the env's
#: draws stay the same with it on (the global torch stream does not: the collector no longer
#: draws the actions from it, so what draws from it later, such as the minibatch order, shifts).
SEED_OFFSET: int = 7_919


def spectrum(steps: int, color: float) -> tuple[torch.Tensor, torch.Tensor, list[int]]:
    """The real FFT's amplitudes of :func:`colored_noise` ``(steps // 2 + 1,)`` (float64):
    ``s_k = max(f_k, 1/steps) ** (-color / 2)``; each term's weight in the samples' variance
    (4, and 2 for the real terms); and the real terms' indices (zero, and Nyquist for even
    ``steps``). A sample's variance before normalising is ``(weight * s**2).sum() / steps**2``."""
    if steps < 2:
        raise ValueError(f"colored noise needs at least 2 steps, got {steps}")
    if not 0.0 <= color <= 4.0:
        raise ValueError(f"color={color} is not within [0, 4]")
    f = torch.fft.rfftfreq(steps, dtype=torch.float64)
    s = f.clamp(min=1.0 / steps).pow(-color / 2.0)
    real_terms = [0] + ([s.numel() - 1] if steps % 2 == 0 else [])
    weight = torch.full_like(s, 4.0)
    weight[real_terms] = 2.0
    return s, weight, real_terms


def colored_noise(
    shape: tuple[int, ...], steps: int, color: float, *, generator: torch.Generator | None = None
) -> torch.Tensor:
    """Gaussian sequences of ``steps`` samples along the last axis, ``shape + (steps,)``, with
    power spectral density proportional to ``f ** -color`` (``f`` from ``1 / steps`` to the
    Nyquist frequency, the zero frequency given the lowest one's power) and every sample
    exactly N(0, 1) (normalised by the spectrum's theoretical, not the draw's empirical,
    variance).

    Each frequency ``k`` of the real FFT gets its :func:`spectrum` amplitude ``s_k`` times a
    standard complex Gaussian; the zero and (even ``steps``) Nyquist terms are real, with a
    real part of variance 2 so that they carry their share. The inverse FFT's sample variance
    is then ``(2 s_0^2 + 4 sum_{0<k<K} s_k^2 + 2 s_K^2) / steps^2`` (``K = steps / 2``), the
    same at every ``t``. Float32."""
    s, weight, real_terms = spectrum(steps, color)
    re = torch.randn(*shape, s.numel(), generator=generator, dtype=torch.float64)
    im = torch.randn(*shape, s.numel(), generator=generator, dtype=torch.float64)
    for k in real_terms:  # the zero and Nyquist terms of a real signal are real
        re[..., k] *= 2**0.5
        im[..., k] = 0.0
    x = torch.fft.irfft(torch.complex(re * s, im * s), n=steps)
    sigma = (weight * s.square()).sum().sqrt() / steps
    return (x / sigma).float()


class ColoredExploration(TensorDictModuleBase):
    """The collection policy of ``actor`` (a TanhNormal ``ProbabilisticActor``) with colored
    noise: it writes ``"action"`` and the actor's log-probability key as the actor does, the
    pre-tanh sample drawn from ``n_envs`` aircraft's sequences at their ``step_count``. The
    actor's parameters are shared, so PPO's updates act on the next collection at once. Under
    any exploration type but TorchRL's ``RANDOM`` (the collector's) it is the actor itself,
    so a deterministic evaluation of it adds no noise."""

    def __init__(
        self,
        actor,
        *,
        n_envs: int,
        color: float,
        horizon: int,
        seed: int = 0,
        device: str | torch.device = "cpu",
    ) -> None:
        super().__init__()
        self.actor = actor
        self.color, self.horizon = float(color), int(horizon)
        self.log_prob_key = actor.log_prob_key
        self.in_keys = [*actor.in_keys, "step_count"]
        self.out_keys = list(dict.fromkeys([*actor.out_keys, "action", self.log_prob_key]))
        self.generator = torch.Generator().manual_seed(int(seed) + SEED_OFFSET)
        self.n_act = int(actor.spec["action"].shape[-1])
        self.device = torch.device(device)
        self.eps = self._draw(int(n_envs))  # (n_envs, n_act, horizon)

    def _draw(self, n: int) -> torch.Tensor:
        eps = colored_noise((n, self.n_act), self.horizon, self.color, generator=self.generator)
        return eps.to(self.device)

    def noise(self, step_count: torch.Tensor) -> torch.Tensor:
        """``(n_envs, n_act)`` standard-normal draws at each aircraft's ``step_count``; an
        aircraft at a block's first step (its episode's first, or each ``horizon`` later) gets
        a fresh sequence first."""
        t = step_count.reshape(-1).long()
        if t.numel() != self.eps.shape[0]:
            raise ValueError(
                f"colored exploration was built for {self.eps.shape[0]} aircraft, the "
                f"collector gave {t.numel()}"
            )
        t = t % self.horizon
        fresh = t == 0
        if bool(fresh.any()):
            idx = fresh.nonzero().reshape(-1)
            self.eps[idx] = self._draw(idx.numel())
        rows = torch.arange(t.numel(), device=self.eps.device)
        return self.eps[rows, :, t.to(self.eps.device)]

    @torch.no_grad()
    def forward(self, td):
        if exploration_type() not in (None, ExplorationType.RANDOM):
            return self.actor(td)
        if "step_count" not in td.keys():
            raise KeyError(
                "colored exploration reads each aircraft's \"step_count\" (TorchRL's "
                "StepCounter, which training.builders.make_env appends)"
            )
        dist = self.actor.get_dist(td)  # writes loc and scale
        base = dist.root_dist
        eps = self.noise(td["step_count"]).reshape(base.loc.shape).to(base.loc)
        pre = base.loc + base.scale * eps
        transform = dist.transforms[0]
        action = transform(pre)
        log_prob = dist.base_dist.log_prob(pre) - _sum_rightmost(
            transform.log_abs_det_jacobian(pre, action), len(dist.event_shape)
        )
        td.set("action", action)
        td.set(self.log_prob_key, log_prob)
        return td


def exploration_policy(
    actor, cfg: Mapping | None, *, n_envs: int, seed: int, recurrent: bool, device="cpu"
):
    """The policy PPO's collector flies: ``actor`` itself for ``algo.exploration.color`` 0
    (white noise, TorchRL's own sampling), else :class:`ColoredExploration`."""
    c = validate_exploration(cfg)
    if c["color"] == 0:
        return actor
    if recurrent:
        raise ConfigError(
            "algo.exploration.color > 0 supports MLP policies only (net.recurrent must be null)"
        )
    return ColoredExploration(
        actor, n_envs=n_envs, color=c["color"], horizon=c["horizon"], seed=seed, device=device
    )


__all__ = ["SEED_OFFSET", "ColoredExploration", "colored_noise", "exploration_policy", "spectrum"]
