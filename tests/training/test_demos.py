"""``algo.demos``, the optimiser as a teacher: training draws seeded apart from the held-out sets,
their bound computed once and then found in the cache, the same for the same seed, the
demonstrations replaying exactly the stored histories, the term teaching an actor, its checks,
and a tiny training run with it on (the real plant, optimiser and PPO)."""

from __future__ import annotations

import math

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict

from harv_torchrl.analysis.optimal import OptimalConfig
from harv_torchrl.checks import ConfigError
from harv_torchrl.controllers import make_controller
from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.envs.flight import fly
from harv_torchrl.evaluation.open_loop import OpenLoop
from harv_torchrl.evaluation.scenarios import states_env
from harv_torchrl.policies.networks import make_actor_critic
from harv_torchrl.training.demo_loss import DEMO_FRACTIONS, DemoLoss
from harv_torchrl.training.demos import (
    bound_training,
    demonstrations,
    training_aircraft,
    visited_aircraft,
    visited_samples,
)
from harv_torchrl.training.schema import KNOT_PERIOD, validate_config, validate_demos
from harv_torchrl.training.teacher import raw_observation
from harv_torchrl.training.trainer import Trainer

from .conftest import TINY_APG, tiny_config

#: A bound that takes seconds: one training aircraft (a draw PARE recovers in 9 s), its 14-s
#: flight, two iterations.
SMALL = {"n": 1, "seed": 3, "warm": "pare", "iterations": 2, "seconds": 14.0, "compile": False}
SMALL_ARGS = SMALL | {"warm": ("pare",)}


_cfg = tiny_config


@pytest.fixture(scope="module")
def env_cfg():
    return OmegaConf.to_container(_cfg().env, resolve=True)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("demo_cache")


@pytest.fixture(scope="module")
def bound(env_cfg, cache):
    """The small bound, computed into a fresh store (log lines kept)."""
    lines: list[str] = []
    record, path = bound_training(env_cfg, log=lines.append, store=cache, **SMALL_ARGS)
    return record, path, lines


def test_draws_are_seeded_training_handovers(env_cfg):
    a, b = training_aircraft(env_cfg, 4, seed=0), training_aircraft(env_cfg, 4, seed=0)
    c = training_aircraft(env_cfg, 4, seed=1)
    assert torch.equal(a.states, b.states) and torch.equal(a.surfaces, b.surfaces)
    assert not torch.equal(a.states, c.states)
    with pytest.raises(ValueError, match=r"demos.n must be in \[1, 4096\] aircraft, got 0"):
        training_aircraft(env_cfg, 0)


def test_the_visited_states_are_the_students_own_before_its_recovery(env_cfg):
    """DAgger's states: each aircraft's state and surfaces at a sample of the student's own
    flight from its handover, after the handover and before its recovered condition began
    (anywhere in the flight for one that does not recover within it); another sample for
    another seed (the same for the same seed: the tiny run's file against a recomputation)."""
    draw = training_aircraft(env_cfg, 2, seed=SMALL["seed"])
    env = draw.env(seconds=10.0, period=0.05)  # PARE's period
    ctrl = make_controller("pare")
    flight = []
    with torch.no_grad():
        for _, td in fly(env, ctrl, 200):
            flight.append((td["plant_state"].clone(), td["surfaces"].clone()))
    began = td["time_to_recover"].squeeze(-1)
    # PARE leaves the first aircraft unrecovered at 10 s; the second's condition begins at 6.65 s
    assert td["recovered"].squeeze(-1).tolist() == [False, True] and float(began[1]) > 5.0
    last = [201, round(float(began[1]) / 0.05)]  # the samples a state may be drawn below
    states = torch.stack([x for x, _ in flight], 1)
    surfaces = torch.stack([u for _, u in flight], 1)
    a = visited_aircraft(draw, "pare", seed=0, seconds=10.0)
    other = visited_aircraft(draw, "pare", seed=1, seconds=10.0)
    assert a.name == "visited" and a.states.shape == (2, 13) and a.surfaces.shape == (2, 3)
    assert not torch.equal(a.states, other.states)
    for v in (a, other):
        for i in range(2):
            k = int((states[i] - v.states[i]).abs().amax(-1).argmin())
            assert torch.equal(states[i, k], v.states[i])  # a sample of the flight, exactly
            assert torch.equal(surfaces[i, k], v.surfaces[i])
            assert 1 <= k < last[i]


def test_the_visited_sample_lies_before_the_recovery_or_the_end():
    """Hand-computed: k = 1 + floor(u (L - 1)), L the sample where the recovered condition
    began, else the one the aircraft ended on (or one past the flight); the handover (0)
    where L <= 1. A recovery counts even when the aircraft reaches the ground later."""
    began = torch.tensor([40, -1, 40, 1, -1, -1, 0])
    ended = torch.tensor([201, 30, 100, 201, 1, 201, 201])
    u = torch.tensor([0.5, 0.999, 0.0, 0.7, 0.3, 0.25, 0.9], dtype=torch.float64)
    k = visited_samples(began, ended, u)
    # 1 + floor(0.5 * 39) = 20; 1 + floor(0.999 * 29) = 29; 1 + 0 = 1; L = 1: 0; ended on the
    # first step: 0; 1 + floor(0.25 * 200) = 51; the condition held from the handover: 0
    assert k.tolist() == [20, 29, 1, 0, 0, 51, 0]
    big = visited_samples(began[:3], ended[:3], torch.full((3,), 1 - 1e-12, dtype=torch.float64))
    assert big.tolist() == [39, 29, 39]  # never the sample the condition began or it ended on


def test_a_recovery_counts_though_the_aircraft_reaches_the_ground_later(monkeypatch):
    """The flight's bookkeeping, on a scripted flight (state = the sample's index): row 0
    recovers from sample 3 (latched at 5) and hits the ground at 8, row 1 ends at 6 and its
    latch flips on only after that, row 2 never recovers nor ends, row 3 is recovered from
    the handover. No state at or after a row's end is ever kept."""
    import harv_torchrl.training.demos as demos_module

    steps, n = 10, 4

    def scripted(env, ctrl, k_max, fast=None):
        assert k_max == steps
        for k in range(steps + 1):
            rec = torch.tensor([k >= 5, k >= 8, False, k >= 2])
            began = torch.tensor([0.3, 0.7, -1.0, 0.0])
            term = torch.tensor([k == 8, k == 6, False, False])
            yield (
                k,
                TensorDict(
                    {
                        "plant_state": torch.full((n, 13), float(k)),
                        "surfaces": torch.full((n, 3), float(k)),
                        "recovered": rec[:, None],
                        "time_to_recover": torch.where(rec, began, -1.0)[:, None],
                        "terminated": term[:, None],
                    },
                    [n],
                ),
            )

    class Scripted(demos_module.Aircraft):
        def env(self, rows=None, *, seconds, period):
            return None

    monkeypatch.setattr(demos_module, "fly", scripted)
    monkeypatch.setattr(demos_module, "make_controller", lambda spec: None)
    monkeypatch.setattr(demos_module, "control_period_of", lambda ctrl: 0.1)
    draw = Scripted("scripted", torch.zeros(n, 13), torch.zeros(n, 3))
    k = torch.stack(
        [visited_aircraft(draw, "x", seed=s, seconds=1.0).states[:, 0] for s in range(200)]
    )
    assert k[:, 0].unique().tolist() == [1.0, 2.0]  # before the condition began (sample 3)
    assert k[:, 1].unique().tolist() == [1.0, 2.0, 3.0, 4.0, 5.0]  # before its end (sample 6)
    assert k[:, 2].min() == 1 and k[:, 2].max() <= steps  # anywhere after the handover
    assert (k[:, 3] == 0).all()  # recovered from the handover: the handover itself
    assert visited_aircraft(draw, "x", seconds=1.0).states.dtype == torch.float32


def test_the_bound_is_stored_then_found_in_the_cache(bound, env_cfg, cache):
    record, path, lines = bound
    assert path is not None and path.is_file() and path.parent == cache
    assert not any("cached" in s for s in lines)
    assert record["demo_settings"]["warm"] == ["pare"] and record["states"].shape == (1, 13)
    again: list[str] = []
    found, same = bound_training(env_cfg, log=again.append, store=cache, **SMALL_ARGS)
    assert same == path and any("cached" in s for s in again)
    assert torch.allclose(
        found["altitude_lost_ft"], record["altitude_lost_ft"], equal_nan=True, rtol=0, atol=0
    )


@pytest.mark.parametrize("shift", [1e-6, 1e-2])
def test_a_draw_a_cpus_rounding_away_finds_its_file_and_another_draw_does_not(
    bound, env_cfg, cache, monkeypatch, shift, tmp_path
):
    """The training draw is simulated in float32, so another CPU draws it a few ulps apart
    (measured: 5e-7 relative): that draw still reads the stored file; a draw 1 % away is
    another draw, and is computed (stopped here before the optimiser runs)."""
    import harv_torchrl.training.demos as demos_module
    from harv_torchrl.evaluation.scenarios import Aircraft

    draw = training_aircraft(env_cfg, SMALL["n"], seed=SMALL["seed"])
    moved = Aircraft(draw.name, draw.states * (1 + shift), draw.surfaces)
    monkeypatch.setattr(demos_module, "training_aircraft", lambda *a, **k: moved)

    def computed(*a, **k):
        raise LookupError("computed")

    monkeypatch.setattr(demos_module, "best_known", computed)
    lines: list[str] = []
    if shift < demos_module.DRAW_RTOL:
        record, path = bound_training(env_cfg, log=lines.append, store=cache, **SMALL_ARGS)
        assert path == bound[1] and any("cached" in s for s in lines)
        assert demos_module.demo_key(moved, record["demo_settings"]) != bound[1].stem
        # a file under its name of before (one hash of draw, settings and plant) is read too
        legacy = tmp_path / "legacy"
        legacy.mkdir()
        name = f"{demos_module.legacy_key(moved, record['demo_settings'])}.pt"
        (legacy / name).write_bytes(bound[1].read_bytes())
        _, path = bound_training(env_cfg, log=lines.append, store=legacy, **SMALL_ARGS)
        assert path == legacy / name
    else:
        with pytest.raises(LookupError, match="computed"):
            bound_training(env_cfg, log=lines.append, store=cache, **SMALL_ARGS)
        assert any("computing it" in s for s in lines)


def test_a_file_under_another_settings_name_is_skipped_and_computed_again(
    bound, env_cfg, tmp_path, monkeypatch, capsys
):
    """A bound copied under the name another setting looks for (its iterations differ) is not
    read as that setting's: the loader compares the settings the file records, warns naming
    the entry that differs, and computes (stopped here before the optimiser runs)."""
    import harv_torchrl.training.demos as demos_module

    other = SMALL_ARGS | {"iterations": 3}
    settings = demos_module.demo_settings(
        other["n"], other["seed"], other["warm"], 3, (0.5, 0.7, 0.85), other["seconds"]
    )
    draw = training_aircraft(env_cfg, SMALL["n"], seed=SMALL["seed"])
    store = tmp_path / "renamed"
    store.mkdir()
    (store / f"{demos_module.demo_key(draw, settings)}.pt").write_bytes(bound[1].read_bytes())

    def computed(*a, **k):
        raise LookupError("computed")

    monkeypatch.setattr(demos_module, "best_known", computed)
    monkeypatch.setattr(demos_module, "SHIPPED", tmp_path / "none")
    with pytest.raises(LookupError, match="computed"):
        bound_training(env_cfg, log=lambda s: None, store=store, **other)
    # the leaf that differs, not the whole nested settings
    assert "computed with other settings: optimal.iterations=2 (asked 3)" in capsys.readouterr().err
    # a record whose demo_settings are not a mapping is computed again too
    record = torch.load(bound[1], weights_only=True)
    target = store / f"{demos_module.demo_key(draw, settings)}.pt"
    torch.save(record | {"demo_settings": ["not", "a", "mapping"]}, target)
    with pytest.raises(LookupError, match="computed"):
        bound_training(env_cfg, log=lambda s: None, store=store, **other)
    assert "demo_settings is a list" in capsys.readouterr().err
    # files written before the settings were recorded are read, nothing computed
    del record["demo_settings"]
    torch.save(record, target)
    read, _ = bound_training(env_cfg, log=lambda s: None, store=store, **other)
    torch.testing.assert_close(
        read["altitude_lost_ft"], bound[0]["altitude_lost_ft"], equal_nan=True, rtol=0, atol=0
    )


def test_a_shipped_file_is_found_by_its_key_when_the_store_has_none(
    bound, env_cfg, tmp_path, monkeypatch
):
    """The package's own demonstration files (the default run's bound) are read like a cached
    one, nothing is computed and nothing is written to the empty store."""
    import harv_torchrl.training.demos as demos_module

    shipped = tmp_path / "shipped"
    shipped.mkdir()
    (shipped / bound[1].name).write_bytes(bound[1].read_bytes())
    monkeypatch.setattr(demos_module, "SHIPPED", shipped)
    empty = tmp_path / "store"
    lines: list[str] = []
    record, path = bound_training(env_cfg, log=lines.append, store=empty, **SMALL_ARGS)
    assert path == shipped / bound[1].name and any("shipped" in s for s in lines)
    assert torch.equal(record["commands"], bound[0]["commands"]) and not empty.exists()


def test_a_bad_file_is_recomputed_and_the_same_seed_gives_the_same_bound(
    bound, env_cfg, tmp_path, capsys
):
    """A truncated stored file is a one-line warning and a fresh computation, and that
    computation (the draw, the optimiser, the re-flights) reproduces the first exactly."""
    bad = tmp_path / "store"
    bad.mkdir()
    target = bad / bound[1].name
    target.write_bytes(bound[1].read_bytes()[:100])  # truncated
    lines: list[str] = []
    record, path = bound_training(env_cfg, log=lines.append, store=bad, **SMALL_ARGS)
    assert path == target and not any("cached" in s for s in lines)
    assert "is not usable" in capsys.readouterr().err
    assert torch.equal(record["commands"], bound[0]["commands"])  # recomputed, the same
    assert torch.allclose(
        record["altitude_lost_ft"], bound[0]["altitude_lost_ft"], equal_nan=True, rtol=0, atol=0
    )
    assert torch.load(target, weights_only=True)["states"].shape == (1, 13)  # and rewritten


def test_demonstrations_replay_the_stored_histories(bound):
    record = bound[0]
    assert bool(record["recovered"].any()), "PARE recovers these training draws"
    pairs = demonstrations(record, control_period=0.1, tail_s=1.0)
    obs, act, who = pairs["observation"], pairs["action"], pairs["aircraft"]
    assert obs.shape[1] == 11 and act.shape == (obs.shape[0], 3) and who.shape == act.shape[:1]
    assert who.unique().tolist() == [0]  # PARE's history, knot-averaged, recovers open loop
    for i in who.unique().tolist():
        mine, seen = act[who == i], obs[who == i]
        # one pair per 0.1-s knot from the handover, the knot's stored command, until the
        # recovery plus the tail
        assert torch.equal(mine, record["commands"][i, : mine.shape[0]].float())
        steps = mine.shape[0]
        # (the re-flight recovers within a few knots of the bound's flight)
        assert steps == pytest.approx(float(record["time_to_recover_s"][i]) / 0.1 + 11, abs=10)
        # each observation is the state the paired command is applied from: the handover's
        # outputs first, then those after one knot of the first command (an env of its own)
        env = states_env(
            record["states"][[i]].float(),
            record["initial_surfaces"][[i]].float(),
            seconds=5.0,
            control_period=0.1,
        )
        td = env.reset()
        first = raw_observation(td)[0]
        td["action"] = mine[:1]
        td = env.step(td)["next"]
        second = raw_observation(td)[0]
        assert torch.allclose(seen[0], first) and torch.allclose(seen[1], second)
        assert not torch.allclose(seen[0], seen[1])
        assert seen[0, 8:].tolist() == pytest.approx([0.3, 0.0, 0.0])  # alpha_d
        # the flight at each pair (where algo.demos.resets starts episodes): the handover's
        # body state and surfaces first, the target, and "before the recovery" up to it only
        body, surf = pairs["plant_state"][who == i], pairs["surfaces"][who == i]
        assert torch.equal(body[0], record["states"][i].float())
        assert torch.equal(surf[0], record["initial_surfaces"][i].float())
        assert torch.allclose(body[1], td["plant_state"][0])  # one knot on
        assert torch.equal(surf[1], mine[0])  # ideal surfaces: the last command
        assert torch.equal(pairs["target"][who == i], seen[:, 8:])
        before = pairs["before_recovery"][who == i]
        k = int(before.sum())
        assert before[:k].all() and not before[k:].any()  # a prefix of the flight
        assert 0 < k < steps  # the tail (1 s after the recovery) lies outside it
        # exactly the samples before the one where the re-flight's held condition began
        fly_env = states_env(
            record["states"][[i]].float(),
            record["initial_surfaces"][[i]].float(),
            seconds=steps * 0.1 + 3.0,  # the latch comes 2 s after the condition's entry
            control_period=0.1,
        )
        ctrl, td = OpenLoop(record["commands"][[i]].float(), 0.1), fly_env.reset()
        for _ in range(steps + 25):
            td = fly_env.step(ctrl(td))["next"]
        assert bool(td["recovered"][0])
        assert k == round(float(td["time_to_recover"][0]) / 0.1)
    with pytest.raises(ValueError, match="0.1 s knots; a policy at 0.05 s"):
        demonstrations(record, control_period=0.05)


def test_the_term_teaches_an_actor(bound, cache, env_cfg):
    torch.manual_seed(0)
    env = HarvSpinEnv(num_envs=1, reset_mode="upset", seed=0)
    actor, _ = make_actor_critic({"hidden": [32, 32], "activation": "tanh"}, env)
    demo = DemoLoss(actor, SMALL | {"minibatch_size": 4096, "store": str(cache)}, env_cfg)
    stats = demo.prepare(log=lambda s: None)
    assert stats["demos/pairs"] == demo.obs.shape[0] > 0
    assert demo.weight_at(0) == 1.0
    opt = torch.optim.Adam(actor.parameters(), lr=3e-3)
    scale = demo.obs.std(0) + 1e-3
    norm = _Norm(demo.obs.mean(0), scale)
    first = demo.loss(norm, 1.0)[1]["demo"]
    for _ in range(150):
        loss, _ = demo.loss(norm, 1.0)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert demo.loss(norm, 1.0)[1]["demo"] < 0.5 * first


def test_a_command_observing_policy_imitates_from_its_last_command(bound, cache, env_cfg):
    """``net.action=rate``: each pair's observation gains the command applied before it, and
    its label is the rate from that command to the demonstrated one, within the rate limits;
    ``position_observed``: the same observation, the demonstrated command as label."""
    from torchrl.envs import TransformedEnv

    from harv_torchrl.transforms.surface_rate import (
        LastCommandObservation,
        SurfaceRateAction,
        limits,
    )

    base = HarvSpinEnv(num_envs=1, reset_mode="upset", seed=0)
    env = TransformedEnv(base, SurfaceRateAction(0.1))
    actor, _ = make_actor_critic({"hidden": [32, 32], "action": "rate"}, env)
    demo = DemoLoss(actor, SMALL | {"store": str(cache)}, env_cfg, command=env.transform)
    demo.prepare(log=lambda s: None)
    pairs = demonstrations(bound[0], control_period=KNOT_PERIOD, tail_s=demo.cfg["tail_s"])
    prev, act, who = pairs["prev_action"], pairs["action"], pairs["aircraft"]
    # in flight order, each command is applied before the aircraft's next pair (ideal
    # surfaces, in travel); its first pair starts from the surfaces at handover
    same = who[1:] == who[:-1]
    assert bool(same.any()) and torch.allclose(prev[1:][same], act[:-1][same])
    first = torch.cat((torch.ones(1, dtype=torch.bool), ~same))
    assert torch.allclose(prev[first], bound[0]["initial_surfaces"][who[first]].float())
    lim = limits()
    assert demo.obs.shape == (act.shape[0], 14)
    assert torch.equal(demo.obs[:, :11], pairs["observation"])
    assert torch.allclose(demo.obs[:, 11:], prev / lim["u_max"])
    want = ((act - prev) / 0.1).clamp(-lim["rate"], lim["rate"])
    assert torch.allclose(demo.act, want, atol=1e-5)
    assert bool((demo.act.abs() == lim["rate"]).any())  # a bang-bang history meets the limit
    assert bool((demo.act.abs() < 0.5 * lim["rate"]).any())
    # net.action=position_observed: the same observations, the demonstrated positions as labels
    env = TransformedEnv(base, LastCommandObservation())
    actor, _ = make_actor_critic({"hidden": [32, 32], "action": "position_observed"}, env)
    seen = DemoLoss(actor, SMALL | {"store": str(cache)}, env_cfg, command=env.transform)
    obs, labels = seen.inputs_and_labels(pairs)
    assert torch.equal(obs, demo.obs) and torch.equal(labels, act)


class _Norm:
    """A stand-in for the env's VecNorm with fixed statistics (what ``normalize_obs`` reads)."""

    initialized = True

    def __init__(self, loc, scale):
        self.loc, self.scale = {"observation": loc}, {"observation": scale}


@pytest.mark.parametrize(
    ("block", "message"),
    [
        ({"n": -1}, "algo.demos.n must be in [0, 4096], got -1"),
        ({"decay": 1.5}, "algo.demos.decay must be in [0, 1], got 1.5"),
        ({"wieght": 1.0}, "algo.demos.wieght is not an option of algo.demos"),
        ({"warm_start": "yes"}, "algo.demos.warm_start must be true or false"),
        ({"resets": 1.5}, "algo.demos.resets must be in [0, 1], got 1.5"),
    ],
)
def test_bad_blocks_name_the_key(block, message):
    with pytest.raises(ConfigError) as err:
        validate_demos(block)
    assert str(err.value).startswith(message)


def test_bad_combinations_are_refused(env_cfg, tmp_path):
    env = HarvSpinEnv(num_envs=1, reset_mode="upset", seed=0)
    actor, _ = make_actor_critic({"hidden": [8]}, env)
    assert not DemoLoss(actor, None, env_cfg).active  # off by default
    with pytest.raises(ConfigError, match="MLP policies only"):
        DemoLoss(actor, {"n": 2}, env_cfg, recurrent=True)
    with pytest.raises(ConfigError, match="env.throttle=true"):
        DemoLoss(actor, {"n": 2}, env_cfg | {"throttle": True})
    with pytest.raises(ConfigError, match="algo.demos.warm='nosuch'"):
        DemoLoss(actor, {"n": 2, "warm": "nosuch"}, env_cfg)
    with pytest.raises(ConfigError, match="algo.demos.warm='rl=/nonexistent/run'"):
        DemoLoss(actor, {"n": 2, "warm": "rl=/nonexistent/run"}, env_cfg)
    with pytest.raises(ConfigError, match="env.control_period=0.05 must be 0.1"):
        DemoLoss(actor, {"n": 2}, env_cfg | {"control_period": 0.05})
    with pytest.raises(ConfigError, match="algo.demos.visited='smc,pare': one controller"):
        DemoLoss(actor, {"n": 2, "visited": "smc,pare"}, env_cfg)
    with pytest.raises(ConfigError, match="algo.demos.visited='rl=/nonexistent/run'"):
        DemoLoss(actor, {"n": 2, "visited": "rl=/nonexistent/run"}, env_cfg)
    with pytest.raises(ConfigError, match="algo.demos.visited='smc' needs algo.demos.n > 0"):
        DemoLoss(actor, {"n": 0, "visited": "smc"}, env_cfg)
    with pytest.raises(ConfigError, match=r"algo.demos.resets=0.5 needs algo.demos.n > 0"):
        DemoLoss(actor, {"n": 0, "resets": 0.5}, env_cfg)
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(ConfigError, match=r"algo.demos.store '.*a_file/demos' cannot be created"):
        DemoLoss(actor, {"n": 2, "store": str(blocker / "demos")}, env_cfg)
    with pytest.raises(ConfigError, match="not algo=apg"):
        Trainer(
            _cfg(
                ["algo=apg", "env=spin", "algo.demos.n=2"],
                base=TINY_APG,
            ),
            "/nonexistent/never_written",
        )


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["net=gru"], "MLP policies only"),
        (["env.throttle=true"], "env.throttle=true set algo.demos.n=0"),
        (["env.control_period=0.05"], "env.control_period=0.05 must be 0.1"),
    ],
)
def test_the_default_demos_refuse_what_they_cannot_teach_before_any_work(extra, message):
    """The default run's demonstrations with a recurrent net, the throttle or another control
    period: refused by the config check itself, before an env, a bank or a bound is built."""
    cfg = _cfg(extra, base=[])  # the default config: algo.demos.n=128
    assert cfg.algo.demos.n > 0
    with pytest.raises(ConfigError, match=message):
        validate_config(cfg)
    validate_config(_cfg([*extra, "algo.demos.n=0"], base=[]))  # the way out it names


def test_the_knot_period_is_the_optimisers():
    assert KNOT_PERIOD == OptimalConfig().period


def test_a_bound_that_recovers_nothing_is_a_config_error(env_cfg, tmp_path):
    env = HarvSpinEnv(num_envs=1, reset_mode="upset", seed=0)
    actor, _ = make_actor_critic({"hidden": [8]}, env)
    # the draw of seed 0 is not recovered by PARE in 14 s
    demo = DemoLoss(actor, SMALL | {"seed": 0, "store": str(tmp_path)}, env_cfg)
    with pytest.raises(ConfigError, match=r"algo.demos: .*no recovery .*\(n=1, warm='pare'"):
        demo.prepare(log=lambda s: None)


def test_a_tiny_run_imitates_the_demonstrations(bound, cache, env_cfg, tmp_path):
    """The default warm start and PPO with the demonstration term (the stored small bound),
    and the states the student (``visited``, here PARE) visits bounded too: their file stored
    under settings of its own, its pairs added to the handovers'; every policy iteration logs
    a finite error at weight * decay**iteration, the critic-only one none."""
    on = [f"algo.demos.{k}={str(v).lower()}" for k, v in SMALL.items()]
    on.append(f"algo.demos.store={cache}")
    on += ["algo.demos.decay=0.5", "algo.demos.weight=2.0", "eval.every=100"]
    on += ["algo.demos.visited=pare", "algo.demos.resets=1.0"]
    trainer = Trainer(_cfg([*on, "eval.validation.n=0"]), tmp_path / "on")
    trainer.fit()
    stats = trainer.demos.stats
    handover_pairs = demonstrations(bound[0])["observation"].shape[0]
    assert stats["demos/pairs"] == handover_pairs and stats["demos/visited_pairs"] > 0
    assert stats["demos/visited_aircraft"] == 1
    assert trainer.demos.obs.shape[0] == handover_pairs + stats["demos/visited_pairs"]
    (visited_file,) = [p for p in cache.glob("*.pt") if p != bound[1]]
    record = torch.load(visited_file, weights_only=True)
    assert record["demo_settings"] == bound[0]["demo_settings"] | {"visited": "pare"}
    assert record["source"][0] != "-" and bool(record["recovered"][0])
    start = visited_aircraft(
        training_aircraft(env_cfg, SMALL["n"], seed=SMALL["seed"]),
        "pare",
        seed=SMALL["seed"],
        seconds=SMALL["seconds"],
    )
    assert torch.equal(record["states"].float(), start.states)  # the student's state, bounded
    # resets=1: PPO's env starts its episodes from the recoveries' states before their
    # recovery, the handovers' and the visited states' (the warm start flew its own resets)
    visited_pairs = demonstrations(record)
    starts = [demonstrations(bound[0])["before_recovery"], visited_pairs["before_recovery"]]
    assert stats["demos/reset_states"] == sum(int(b.sum()) for b in starts) > 0
    resets = trainer.env.base_env.resets
    assert resets.reference_share == 1.0
    assert resets.reference_states.shape == (stats["demos/reset_states"], 13)
    assert torch.equal(resets.reference_states[0], bound[0]["states"][0].float())  # a handover
    fresh = trainer.env.base_env.reset()["plant_state"]
    assert bool((fresh[:, None, :] == resets.reference_states[None]).all(-1).any(-1).all())
    first, *policy_iters = trainer.history
    assert "losses/demo" not in first  # critic_warmup_iters=1: critic only
    assert len(policy_iters) == 2
    for k, s in enumerate(policy_iters, start=1):
        assert math.isfinite(s["losses/demo"]) and s["losses/demo"] > 0
        assert s["losses/demo_weight"] == pytest.approx(2.0 * 0.5**k)


def _default_block():
    block = _cfg(base=[]).algo.demos
    warm = [w.strip() for w in block.warm.split(",")]
    return block, warm


def test_the_shipped_bound_has_the_default_runs_settings():
    """The file in harv_torchrl/data/demos was computed with what ``python train.py``'s block
    asks for (the slow test below checks the draw too)."""
    import harv_torchrl.training.demos as demos_module
    from harv_torchrl.envs.cache import load_data

    block, warm = _default_block()
    expected = demos_module.demo_settings(
        block.n, block.seed, warm, block.iterations, DEMO_FRACTIONS, block.seconds
    )
    shipped = sorted(demos_module.SHIPPED.glob("*.pt"))
    assert [load_data(f)["demo_settings"] for f in shipped] == [expected]
    # and its name is found by today's settings and plant (a physics edit makes it stale)
    assert shipped[0].name.startswith(demos_module.demo_prefix(expected) + "-")


def test_a_relative_policy_warm_start_resolves_from_any_directory(tmp_path, monkeypatch):
    from harv_torchrl.training.demos import PROJECT_ROOT, resolve_warm

    monkeypatch.chdir(tmp_path)
    spec = resolve_warm("rl=docs/policies/generalist")
    assert spec == f"rl={PROJECT_ROOT / 'docs/policies/generalist'}"
    assert resolve_warm("smc") == "smc" and resolve_warm("rl=nowhere") == "rl=nowhere"


@pytest.mark.slow
def test_the_default_run_finds_its_shipped_bound(tmp_path):
    """``python train.py``'s demonstration block finds the file in harv_torchrl/data/demos, on
    any CPU, so the default run reads it instead of a 16-minute optimisation (a change to the
    plant, the draw or the settings makes it stale: recompute it with the block and ship the
    new file)."""
    import harv_torchrl.training.demos as demos_module

    block, warm = _default_block()
    env = OmegaConf.to_container(_cfg(base=[]).env, resolve=True)
    aircraft = demos_module.training_aircraft(env, block.n, seed=block.seed)
    settings = demos_module.demo_settings(
        block.n, block.seed, warm, block.iterations, DEMO_FRACTIONS, block.seconds
    )
    # found by its settings' prefix and a draw within a CPU's float32 rounding of its own
    prefix = demos_module.demo_prefix(settings)
    shipped = sorted(demos_module.SHIPPED.glob(f"{prefix}-*.pt"))
    assert len(shipped) == 1, sorted(demos_module.SHIPPED.glob("*.pt"))
    assert demos_module.same_draw(torch.load(shipped[0], weights_only=True), aircraft)
