"""``algo.exploration`` (colored noise for PPO's collection): the sequences' marginal and spectrum,
the collection policy's draws and log-probabilities against the actor's own TanhNormal, its
determinism per seed, the config's checks, and a tiny training run with it on."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict

from harv_torchrl.checks import ConfigError
from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.policies.networks import make_actor_critic
from harv_torchrl.training.colored_noise import (
    ColoredExploration,
    colored_noise,
    exploration_policy,
    spectrum,
)
from harv_torchrl.training.schema import validate_exploration
from harv_torchrl.training.trainer import Trainer

from .conftest import tiny_config


def _noise(color, n=4000, steps=256, seed=0):
    return colored_noise((n,), steps, color, generator=torch.Generator().manual_seed(seed))


@pytest.mark.parametrize("color", [0.0, 0.5, 1.0, 2.0])
def test_every_sample_is_standard_normal(color):
    """Normalised by the spectrum's variance, not the draw's: over 4,000 sequences the samples at
    each of three times have mean 0 and variance 1 (within the sampling error of 4,000 draws)."""
    x = _noise(color)
    for t in (0, 100, 255):
        col = x[:, t].double()
        assert abs(float(col.mean())) < 0.07
        assert abs(float(col.var()) - 1.0) < 0.08


@pytest.mark.parametrize("color", [0.0, 0.5, 1.0, 2.0])
def test_the_power_spectrum_falls_as_f_to_the_minus_color(color):
    """The periodogram averaged over the sequences, fitted in log-log over its interior
    frequencies, has slope -color."""
    x = _noise(color, n=2000).double()
    power = torch.fft.rfft(x).abs().square().mean(0)[1:-1]
    f = torch.fft.rfftfreq(x.shape[-1], dtype=torch.float64)[1:-1]
    lf, lp = f.log(), power.log()
    slope = float(((lf - lf.mean()) * (lp - lp.mean())).sum() / (lf - lf.mean()).square().sum())
    assert slope == pytest.approx(-color, abs=0.05)


def test_correlation_in_time_grows_with_the_color():
    """Lag-1 autocorrelation: none for white noise, then growing with the color."""
    lag1 = []
    for color in (0.0, 0.5, 1.0, 2.0):
        x = _noise(color)
        lag1.append(float((x[:, 1:] * x[:, :-1]).mean()))
    assert abs(lag1[0]) < 0.02
    assert lag1[1] > 0.2 and lag1[2] > lag1[1] + 0.2 and lag1[3] > 0.9


@pytest.mark.parametrize("steps", [2, 3, 4, 5, 7, 8, 17, 256])
@pytest.mark.parametrize("color", [0.0, 0.5, 1.0, 2.0, 4.0])
def test_the_normalisation_is_exact_at_every_sample(steps, color):
    """Each FFT term pushed through the inverse FFT alone, its variance share summed: with the
    real parts of variance 2 on the real terms (zero; Nyquist for even lengths) and 1 elsewhere,
    the imaginary parts 1 elsewhere and 0 there, every sample's variance over the closed-form
    normaliser is 1 to rounding, odd and even lengths alike."""
    s, weight, real_terms = spectrum(steps, color)
    var = torch.zeros(steps, dtype=torch.float64)
    for k in range(s.numel()):
        unit = torch.zeros(s.numel(), dtype=torch.complex128)
        unit[k] = s[k]
        var += (2.0 if k in real_terms else 1.0) * torch.fft.irfft(unit, n=steps).square()
        if k not in real_terms:
            unit[k] = 1j * s[k]
            var += torch.fft.irfft(unit, n=steps).square()
    sigma2 = float((weight * s.square()).sum()) / steps**2
    assert torch.allclose(var / sigma2, torch.ones(steps, dtype=torch.float64), atol=1e-10)


@pytest.mark.parametrize("steps", [7, 8])
def test_short_red_sequences_are_standard_normal_too(steps):
    """Where the zero and Nyquist terms carry most of the variance (color 2, 7 and 8 samples),
    20,000 draws still have variance 1 at every sample: their real parts' factor is applied."""
    x = colored_noise((20_000,), steps, 2.0, generator=torch.Generator().manual_seed(1)).double()
    assert torch.allclose(x.var(0), torch.ones(steps, dtype=torch.float64), atol=0.04)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="at least 2 steps"):
        colored_noise((1,), 1, 1.0)
    with pytest.raises(ValueError, match=r"color=5.0 is not within \[0, 4\]"):
        colored_noise((1,), 8, 5.0)


@pytest.fixture(scope="module")
def actor():
    torch.manual_seed(0)
    env = HarvSpinEnv(num_envs=1, reset_mode="upset", seed=0)
    actor, _ = make_actor_critic({"hidden": [16], "activation": "tanh"}, env)
    with torch.no_grad():  # some state dependence (the initial last layer is scaled by 0.01)
        for p in actor.parameters():
            p.add_(0.3 * torch.randn_like(p))
    return actor


def _td(n, step, seed=0):
    """``n`` aircraft's observations (random, fixed by ``seed``) at episode step ``step``."""
    n_obs = (
        HarvSpinEnv(num_envs=1, reset_mode="upset", seed=0)
        .observation_spec["observation"]
        .shape[-1]
    )
    obs = torch.randn(n, n_obs, generator=torch.Generator().manual_seed(seed))
    return TensorDict(
        {"observation": obs, "step_count": torch.full((n, 1), step, dtype=torch.int64)},
        batch_size=[n],
    )


def test_the_draws_are_the_sequences_at_each_step_count(actor):
    """The action is the TanhNormal's transform of ``loc + scale * eps[:, :, t]``, t the step
    count; its log-probability is the actor's own density of that action; consecutive steps read
    consecutive samples of one sequence, and a new episode (step 0) draws a new sequence."""
    n, horizon = 3, 8
    explorer = ColoredExploration(actor, n_envs=n, color=1.0, horizon=horizon, seed=0)
    out0 = explorer(_td(n, 0))
    first = explorer.eps.clone()
    for t in range(1, 4):
        td = explorer(_td(n, t))
        assert torch.equal(explorer.eps, first)  # the same sequences along an episode
        dist = actor.get_dist(_td(n, t))
        pre = dist.root_dist.loc + dist.root_dist.scale * first[:, :, t]
        # TorchRL's own sample-and-score of that pre-tanh value (no tanh inverted)
        dist.base_dist.sample = lambda shape=(), pre=pre: pre
        action, log_prob = dist.sample_and_log_prob()
        assert torch.equal(td["action"], action)
        assert torch.allclose(td["action_log_prob"], log_prob, atol=1e-6)
    dist = actor.get_dist(_td(n, 0))
    pre = dist.root_dist.loc + dist.root_dist.scale * first[:, :, 0]
    assert torch.allclose(out0["action"], dist.transforms[0](pre), atol=1e-6)
    explorer(_td(n, 0))  # every aircraft starts an episode: fresh sequences
    assert not torch.equal(explorer.eps, first)
    before = explorer.eps.clone()
    explorer(_td(n, horizon))  # a block's end within an episode: fresh too
    assert not torch.equal(explorer.eps, before)
    again = explorer.eps.clone()
    td = explorer(_td(n, horizon + 1))  # ... read from its second sample on
    assert torch.equal(explorer.eps, again)
    dist = actor.get_dist(_td(n, horizon + 1))
    pre = dist.root_dist.loc + dist.root_dist.scale * again[:, :, 1]
    assert torch.allclose(td["action"], dist.transforms[0](pre), atol=1e-6)


def test_a_deterministic_evaluation_of_it_adds_no_noise(actor):
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    explorer = ColoredExploration(actor, n_envs=2, color=1.0, horizon=8, seed=0)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        a = explorer(_td(2, 3))["action"]
        b = actor(_td(2, 3))["action"]
        explorer(_td(2, 3).exclude("step_count"))  # no episode clock needed without noise
    assert torch.equal(a, b)
    with set_exploration_type(ExplorationType.RANDOM):
        assert not torch.equal(explorer(_td(2, 3))["action"], b)


def test_only_the_aircraft_at_a_new_block_redraw(actor):
    explorer = ColoredExploration(actor, n_envs=2, color=0.5, horizon=16, seed=3)
    before = explorer.eps.clone()
    td = _td(2, 5)
    td["step_count"][1] = 0
    explorer(td)
    assert torch.equal(explorer.eps[0], before[0])
    assert not torch.equal(explorer.eps[1], before[1])


def test_the_draws_are_deterministic_per_seed(actor):
    a = ColoredExploration(actor, n_envs=4, color=1.0, horizon=32, seed=5)
    b = ColoredExploration(actor, n_envs=4, color=1.0, horizon=32, seed=5)
    c = ColoredExploration(actor, n_envs=4, color=1.0, horizon=32, seed=6)
    for t in (0, 1, 2):
        xa, xb, xc = (e(_td(4, t))["action"] for e in (a, b, c))
        assert torch.equal(xa, xb)
        assert not torch.equal(xa, xc)


def test_the_aircraft_count_and_step_count_are_checked(actor):
    explorer = ColoredExploration(actor, n_envs=2, color=1.0, horizon=8)
    with pytest.raises(ValueError, match="built for 2 aircraft, the collector gave 3"):
        explorer(_td(3, 1))
    with pytest.raises(KeyError, match="step_count"):
        explorer(_td(2, 1).exclude("step_count"))


@pytest.mark.parametrize(
    ("block", "message"),
    [
        ({"color": -0.5}, "algo.exploration.color"),
        ({"color": 4.5}, "algo.exploration.color"),
        ({"color": "pink"}, "algo.exploration.color must be a number, got 'pink'"),
        ({"horizon": 1}, "algo.exploration.horizon"),
        ({"colour": 1.0}, "algo.exploration"),
    ],
)
def test_bad_blocks_name_the_key(block, message):
    with pytest.raises(ConfigError) as err:
        validate_exploration(block)
    assert str(err.value).startswith(message)


def test_off_by_default_the_collector_flies_the_actor_itself(actor):
    assert validate_exploration(None) == {"color": 0.0, "horizon": 1024}
    assert exploration_policy(actor, None, n_envs=4, seed=0, recurrent=False) is actor
    env = HarvSpinEnv(num_envs=1, reset_mode="upset", seed=0)
    gru, _ = make_actor_critic({"hidden": [8], "recurrent": "gru", "recurrent_size": 8}, env)
    assert exploration_policy(gru, {"color": 0.0}, n_envs=1, seed=0, recurrent=True) is gru
    with pytest.raises(ConfigError, match="MLP policies only"):
        exploration_policy(gru, {"color": 1.0}, n_envs=1, seed=0, recurrent=True)


_cfg = tiny_config


def test_a_tiny_run_collects_with_colored_noise(tmp_path):
    """The default warm start, then PPO collecting with pink noise: the collector flies the
    explorer, every iteration's collected log-probabilities are the loss's own (no frame more
    than a nat apart), and the policy iterations step."""
    extra = [
        "algo.exploration.color=1.0",
        "algo.exploration.horizon=16",
        "eval.every=100",
        "eval.validation.n=0",
    ]
    cfg = _cfg(extra)
    trainer = Trainer(cfg, tmp_path / "run")
    assert isinstance(trainer.explorer, ColoredExploration)
    assert trainer.explorer.actor is trainer.actor
    built = trainer.explorer.generator.get_state()
    calls = []
    noise = trainer.explorer.noise
    trainer.explorer.noise = lambda steps: calls.append(steps.clone()) or noise(steps)
    trainer.fit()
    # the collector flew it: once per control period of every collected step (and a dry run)
    assert len(calls) >= 3 * 64 // 4
    assert not torch.equal(trainer.explorer.generator.get_state(), built)
    assert len(trainer.history) == 3
    for stats in trainer.history:
        assert stats["losses/unscorable_fraction"] == 0.0
    assert all(math.isfinite(s["losses/policy"]) for s in trainer.history[1:])
    assert trainer.history[-1]["losses/approx_kl"] > 0
    # the checkpoint keeps the noise's stream, and a resumed run continues it
    saved = trainer.explorer.generator.get_state()
    resumed = Trainer(_cfg([*extra, f"resume={tmp_path / 'run'}"]), tmp_path / "resumed")
    assert torch.equal(resumed.explorer.generator.get_state(), saved)


def test_a_recurrent_net_is_refused_before_any_work(tmp_path):
    with pytest.raises(ConfigError, match="algo.exploration.color > 0 supports MLP policies"):
        Trainer(_cfg(["net=gru", "algo.exploration.color=0.5"]), tmp_path)
