"""Every bad ``train.py`` input is one line, exit code 2, before any work: the exact line for
each case a hostile user tried (issue 14), through the same entry point ``train.py`` calls on
the composed config."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_dir

from harv_torchrl import CONF_DIR
from harv_torchrl.training import main_entry

from .conftest import TINY, run_train


def _compose(overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


CASES = [
    ("algo.lr=abc", "train.py: error: algo.lr must be a number, got 'abc'"),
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
]


@pytest.mark.parametrize(("override", "line"), CASES, ids=[c[0] for c in CASES])
def test_each_bad_override_is_one_exact_line_before_any_work(override, line, tmp_path, capsys):
    env = ["env=mixed"] if ("mixture" in override or "action_delay" in override) else []
    cfg = _compose([*TINY, *env, override])
    code, metrics = main_entry(cfg, tmp_path / "run")
    err = capsys.readouterr().err
    assert code == 2 and metrics == {}
    assert err == line + "\n"
    # before any work: no checkpoint, policy or event file was written
    assert not list(tmp_path.rglob("*.pt")) and not list(tmp_path.rglob("events.*"))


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
