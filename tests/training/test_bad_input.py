"""Every bad ``train.py`` input is one line, exit code 2, before any work: the exact line for
each case a hostile user tried, through the same entry point ``train.py`` calls on
the composed config."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_dir

from harv_torchrl import CONF_DIR
from harv_torchrl.training import main_entry
from harv_torchrl.training.overrides import check_composition

from .conftest import TINY, run_train


def _compose(overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


CASES = [
    ("algo.lr=abc", "train.py: error: algo.lr must be a number, got 'abc'"),
    ("algo.lr=-1", "train.py: error: algo.lr must be in (0, 1], got -1"),
    (
        "algo.frames_per_batch=63",
        "train.py: error: algo.frames_per_batch=63 must be a multiple of env.num_envs=4",
    ),
    (
        "algo.critic_input=oracle",
        "train.py: error: algo.critic_input='oracle' is not one of observation, privileged",
    ),
    ("seed=abc", "train.py: error: seed must be an integer, got 'abc'"),
    ("seed=1.5", "train.py: error: seed must be an integer, got 1.5"),
    ("env.num_envs=0", "train.py: error: env.num_envs must be in [1, 1e+06], got 0"),
    (
        "env.control_period=0.033",
        "train.py: error: env.control_period=0.033 must be a positive multiple of dt=0.01",
    ),
    ("checkpoint.every=0", "train.py: error: checkpoint.every must be in [1, inf], got 0"),
    ("eval.every=0", "train.py: error: eval.every must be in [1, inf], got 0"),
    ("algo.total_frames=-5", "train.py: error: algo.total_frames must be in [1, 1e+10], got -5"),
    ("progress=maybe", "train.py: error: progress must be true or false, got 'maybe'"),
    ("env.action_delay=3", "train.py: error: env.action_delay must be in [0, 1], got 3"),
    (
        "env.reset_mode=spun",
        "train.py: error: env.reset_mode='spun' is not one of "
        "('spin', 'upset', 'departure', 'mixed', 'states')",
    ),
    (
        "+env.mixture.spinn=1",
        "train.py: error: env.mixture keys ['spinn'] are not among ('spin', 'departure', 'upset')",
    ),
    # the schema (harv_torchrl/training/schema.py): types, nested blocks, physical ranges
    ("env.num_envs=4.0", "train.py: error: env.num_envs must be an integer, got 4.0"),
    (
        "seed=" + "9" * 400,
        "train.py: error: seed must be in [0, 9.22337e+18], got "
        + "9" * 57
        + "... (400 characters)",
    ),
    (
        "eval.validation.seconds=-5",
        "train.py: error: eval.validation.seconds must be in (0, 600], got -5",
    ),
    (
        "eval.validation.seconds=abc",
        "train.py: error: eval.validation.seconds must be a number, got 'abc'",
    ),
    (
        "eval.validation.every=0",
        "train.py: error: eval.validation.every must be in [1, inf], got 0",
    ),
    (
        "env.param_spread={coef:5,mass:5,inertia:5}",
        "train.py: error: env.param_spread.coef must be in [0, 0.95], got 5",
    ),
    ("env.param_spread.mass=nan", "train.py: error: env.param_spread.mass must be finite, got nan"),
    ("env.target_alpha=nan", "train.py: error: env.target_alpha must be finite, got nan"),
    (  # an integer beyond any float
        "env.target_alpha=1" + "0" * 400,
        "train.py: error: env.target_alpha must be finite, got 100000000000000000000000000000000"
        "000000000000000000000000... (401 characters)",
    ),
    (
        "env.failure_penalty=1e308",
        "train.py: error: env.failure_penalty must be in [0, 1e+06], got 1e+308",
    ),
    ("net.hidden=[40000,40000]", "train.py: error: net.hidden[0] must be in [1, 4096], got 40000"),
    (
        "net.action=speed",
        "train.py: error: net.action='speed' is not one of position, position_observed, rate",
    ),
    ("net.rate_scale=0", "train.py: error: net.rate_scale must be in (0, 100], got 0"),
    (
        "net.action=rate env.throttle=true",
        "train.py: error: net.action=rate observes or commands the three surfaces only; "
        "env.throttle=true adds a throttle action it does not cover (set net.action=position "
        "or env.throttle=false)",
    ),
    (
        "+algo.totl_frames=100",
        "train.py: error: algo.totl_frames is not an option of algo; choose from apg, "
        "behaviour_log_prob, clip_epsilon, critic_coeff, critic_input, critic_warmup_iters, demos, "
        "entropy_coeff, epochs, exploration, frames_per_batch, gae_lambda, gamma, "
        "loss_critic_type, lr, lr_schedule, max_grad_norm, minibatch_size, name, smoothness, "
        "teacher, total_frames",
    ),
    (
        "+sed=1",
        "train.py: error: sed is not an option of the config; choose from checkpoint, device, "
        "eval, progress, resume, seed, threads",
    ),
    (
        "+algo.teacher.lrr=1",
        "train.py: error: algo.teacher.lrr is not an option of algo.teacher; choose from "
        "beta_end, epochs, init_std, iterations, lr, max_samples, minibatch_size, name, options, "
        "steps",
    ),
    (
        "+logger.bakend=csv",
        "train.py: error: logger.bakend is not an option of logger; choose from _target_, backend",
    ),
    ("device=gpu", "train.py: error: device 'gpu' is not cpu, cuda or cuda:N"),
    ("threads=1025", "train.py: error: threads must be in [1, 1024], got 1025"),
]


@pytest.mark.parametrize(("override", "line"), CASES, ids=[c[0] for c in CASES])
def test_each_bad_override_is_one_exact_line_before_any_work(override, line, tmp_path, capsys):
    env = ["env=mixed"] if ("mixture" in override or "action_delay" in override) else []
    cfg = _compose([*TINY, *env, *override.split(" ")])  # one override, or two
    code, metrics = main_entry(cfg, tmp_path / "run")
    err = capsys.readouterr().err
    assert code == 2 and metrics == {}
    assert err == line + "\n"
    # before any work: no checkpoint, policy or event file was written
    assert not list(tmp_path.rglob("*.pt")) and not list(tmp_path.rglob("events.*"))


MISSPELT = [
    ("env.num_env=4", "env.num_env is not a key of env; choose from _target_, action_delay, "),
    ("sed=1", "sed is not a key of the config; choose from algo, checkpoint, device, env, eval, "),
    ("algo.totl_frames=100", "algo.totl_frames is not a key of algo; choose from "),
    (
        "reward.two_phase.w_pp=1",
        "reward.two_phase.w_pp is not a key of reward.two_phase; choose from _target_, bonus_",
    ),
    ("hydra/launcher=nope", "unknown hydra/launcher 'nope'; valid options: basic, joblib, "),
    ("net.hidden=[1,", "cannot parse the override 'net.hidden=[1,': "),
]


@pytest.mark.parametrize(("override", "start"), MISSPELT, ids=[c[0] for c in MISSPELT])
def test_misspelt_keys_and_options_are_one_line_before_hydra_runs(override, start):
    with pytest.raises(ValueError) as err:
        check_composition(["seed=0,1", override], CONF_DIR)  # a sweep takes its first value
    msg = str(err.value)
    assert msg.startswith(start) and "\n" not in msg
    check_composition(["-m", "seed=0,1", "algo.lr=interval(1e-4,1e-3)"], CONF_DIR)  # fine


def test_a_misspelt_key_on_the_command_line_is_exit_2_without_a_run_dir(tmp_path):
    proc = run_train(["env.num_env=4", f"hydra.run.dir={tmp_path / 'run'}"])
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith("train.py: error: env.num_env is not a key of env; choose")
    assert proc.stderr.count("\n") == 1
    assert not (tmp_path / "run").exists()


def test_resuming_with_another_net_is_one_line(tiny_run, tmp_path, capsys):
    cfg = _compose([*TINY, "net=64x64", f"resume={tiny_run}"])
    code, _ = main_entry(cfg, tmp_path / "run")
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0
    assert err.startswith(
        f"train.py: error: checkpoint '{tiny_run}' does not "
        "fit this run's networks (net.hidden=[64, 64]"
    )
    assert "size mismatch" in err and "resume with the net it was trained with" in err


def test_the_command_line_prints_the_same_line_with_exit_code_2(tmp_path):
    proc = run_train([*TINY, "algo.total_frames=-5", f"hydra.run.dir={tmp_path}"])
    assert proc.returncode == 2
    assert proc.stderr == "train.py: error: algo.total_frames must be in [1, 1e+10], got -5\n"
    assert not (tmp_path / "policy.pt").exists()
