"""A tiny ``train.py`` run, resume, a two-job multirun and bad overrides, as a user runs them."""

from __future__ import annotations

import glob
import json

import pytest
import torch
import yaml
from hydra import compose, initialize_config_dir
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from harv_torchrl import CONF_DIR
from harv_torchrl.cli import main as harv
from harv_torchrl.policies.checkpoint import load
from harv_torchrl.training.trainer import Trainer

from .conftest import TINY, run_train

EXPECTED_TAGS = {
    "train/episode_return",
    "train/recovery_rate",
    "reward/rate_sq",
    "reward/alpha_err",
    "reward/part_two_phase",
    "reward/part_shaping",
    "losses/approx_kl",
    "losses/clipfrac",
    "losses/explained_variance",
    "losses/entropy",
    "losses/policy",
    "losses/value",
    "losses/grad_norm",
    "charts/lr",
    "charts/fps",
    "eval/recovered",
    "eval/altitude_lost_ft",
    "time/collect_s",
    "time/update_s",
    "time/eval_s",
    "time/elapsed_s",
    "eval/validation_success_rate",
    "eval/validation_altitude_lost_p50_ft",
    "eval/validation_spins_success_rate",
    "eval/validation_score",
    "reward/part_altitude",
}


def test_tiny_run_writes_events_checkpoint_figure_and_policy(tiny_run):
    events = glob.glob(str(tiny_run / "tb" / "events.out.tfevents.*"))
    assert events
    ea = EventAccumulator(events[0])
    ea.Reload()
    missing = EXPECTED_TAGS - set(ea.Tags()["scalars"])
    # train/* episode statistics need a finished episode; the tiny run has none.
    assert missing <= {"train/episode_return", "train/recovery_rate"}, missing
    assert "eval/figure" in ea.Tags()["images"]
    ck = load(tiny_run)
    assert ck["frames"] == 128 and ck["iteration"] == 2
    assert (tiny_run / "eval_figure.png").read_bytes()[:4] == b"\x89PNG"
    assert (tiny_run / "policy.pt").exists() and (tiny_run / "config.yaml").exists()
    # The best evaluation's policy is kept beside the final one, with its metrics.
    best = json.loads((tiny_run / "best_metrics.json").read_text())
    assert (tiny_run / "best_policy.pt").exists() and best["frames"] in (64, 128)
    assert (tiny_run / "best_eval_figure.png").read_bytes()[:4] == b"\x89PNG"
    metrics = json.loads((tiny_run / "metrics.json").read_text())
    assert metrics["frames"] == 128 and "altitude_lost_ft" in metrics


def test_resume_continues_from_saved_frames_with_the_same_optimizer_state(tiny_run, tmp_path):
    before = load(tiny_run)
    proc = run_train(
        [*TINY, "algo.total_frames=192", f"resume={tiny_run}", f"hydra.run.dir={tmp_path}"]
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    after = load(tmp_path)
    assert after["frames"] == 192 and after["iteration"] == 3
    # Adam's step count continued from the saved state: one more batch of 2 epochs x 2 minibatches.
    steps_before = before["optimizer"]["state"][0]["step"]
    assert after["optimizer"]["state"][0]["step"] == steps_before + 4
    assert not torch.equal(
        next(iter(after["actor"].values())), next(iter(before["actor"].values()))
    )


def _compose(overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def test_resume_carries_the_best_policy_unless_its_selection_changed(tiny_run, tmp_path, capsys):
    """The checkpoint carries the score ``best_policy.pt`` was kept with and the settings it
    was scored under: a run resumed into a new directory with the same settings starts with
    that score and a copy of the best policy's files (so only a better one replaces it); with
    other settings it chooses afresh and says so. Any changed key of the config is named."""
    saved = load(tiny_run)["best"]
    assert saved is not None and len(saved["score"]) == 3  # (validation, success, score)
    assert saved["selection"]["validation"]["n"] == 2
    same = Trainer(_compose([*TINY, f"resume={tiny_run}"]), tmp_path / "same")
    assert same.evals.best_score == tuple(saved["score"])
    for name in ("best_policy.pt", "best_metrics.json", "best_eval_figure.png"):
        assert (tmp_path / "same" / name).read_bytes() == (tiny_run / name).read_bytes()
    assert "differ" not in capsys.readouterr().err
    other = Trainer(
        _compose([*TINY, "eval.validation.smoothness=0", "algo.lr=1e-4", f"resume={tiny_run}"]),
        tmp_path / "other",
    )
    assert other.evals.best_score is None
    assert not (tmp_path / "other" / "best_policy.pt").exists()
    err = capsys.readouterr().err
    assert "algo.lr, eval.validation.smoothness" in err
    assert "the next evaluation chooses the best policy afresh" in err
    # what the settings leave out: how often it validates
    often = Trainer(
        _compose([*TINY, "eval.validation.every=4", f"resume={tiny_run}"]), tmp_path / "often"
    )
    assert often.evals.best_score == tuple(saved["score"])


def test_the_last_checkpoint_holds_the_score_of_the_final_evaluation(tmp_path):
    """The final policy is evaluated after the last in-loop checkpoint; the checkpoint is
    written again after it, so a best policy chosen there is on record."""
    cfg = _compose([*TINY, "eval.every=3", "eval.validation.every=3", "logger=none"])
    Trainer(cfg, tmp_path).fit()  # 2 iterations: no evaluation before the final one
    best = json.loads((tmp_path / "best_metrics.json").read_text())
    saved = load(tmp_path)["best"]
    assert best["frames"] == 128 and saved is not None
    assert saved["score"][0] == 2  # chosen on validation


@pytest.mark.parametrize(
    ("best", "needle"),
    [("abc", "best is not"), ({"score": "abc", "selection": {}}, "best is not")],
)
def test_a_checkpoint_with_a_bad_best_record_is_a_clear_error(tiny_run, tmp_path, best, needle):
    from harv_torchrl.policies.checkpoint import CheckpointError

    obj = load(tiny_run) | {"best": best}
    torch.save(obj, tmp_path / "checkpoint.pt")
    with pytest.raises(CheckpointError, match=needle):
        Trainer(_compose([*TINY, f"resume={tmp_path}"]), tmp_path / "run")


def test_resume_from_a_missing_checkpoint_is_a_clear_error(tmp_path, capsys):
    # train.py's own entry in-process (its exit code 2 on the command line is test_bad_input's)
    from harv_torchrl.training import main_entry

    code, _ = main_entry(_compose([*TINY, f"resume={tmp_path / 'nope'}"]), tmp_path / "r")
    err = capsys.readouterr().err
    assert code == 2
    assert "does not exist" in err and err.strip().count("\n") == 0


def test_resume_from_a_corrupt_checkpoint_overwrites_nothing(tmp_path, capsys):
    from harv_torchrl.training import main_entry

    bad = tmp_path / "checkpoint.pt"
    bad.write_bytes(b"not a checkpoint")
    code, _ = main_entry(_compose([*TINY, f"resume={bad}"]), tmp_path)
    assert code == 2 and "corrupt" in capsys.readouterr().err
    assert bad.read_bytes() == b"not a checkpoint"


def test_optuna_search_runs_trials_and_each_run_has_an_hparams_summary(tmp_path, capsys):
    """``hydra/sweeper=optuna +sweep=ppo``: two TPE trials of a tiny run minimise what
    ``train.py`` returns; the study's best parameters are the ones ``conf/sweep/ppo.yaml`` names,
    its best value is the lower of the two runs' objectives, and each run's TensorBoard events
    carry an HParams summary with that objective."""
    proc = run_train(
        [
            "-m",
            "hydra/sweeper=optuna",
            "+sweep=ppo",
            "hydra.sweeper.n_trials=2",
            *TINY,
            "algo.total_frames=64",
            f"hydra.sweep.dir={tmp_path}",
        ]
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = yaml.safe_load((tmp_path / "optimization_results.yaml").read_text())
    assert set(result["best_params"]) == {
        "algo.lr",
        "algo.entropy_coeff",
        "algo.clip_epsilon",
        "reward.action_rate.weight",
    }
    assert 1e-4 <= result["best_params"]["algo.lr"] <= 1e-3
    runs = sorted(p for p in tmp_path.iterdir() if p.is_dir() and (p / "tb").is_dir())
    assert len(runs) == 2
    assert min(_objective(run) for run in runs) == pytest.approx(result["best_value"])
    assert harv(["summarize", str(tmp_path)]) == 0
    assert "algo.lr=" in capsys.readouterr().out


def _objective(run):
    """The run's HParams summary objective (the summary and its plugin data must exist)."""
    for f in (run / "tb").glob("events*"):
        ea = EventAccumulator(str(f))
        ea.Reload()
        if "hparam/objective" in ea.Tags()["scalars"]:
            assert "_hparams_/experiment" in ea.PluginTagToContent("hparams")
            return ea.Scalars("hparam/objective")[0].value
    raise AssertionError(f"no hparam/objective in {run}")


@pytest.mark.parametrize(
    ("override", "needle"),
    [
        ("net=bogus", "'bogus'"),
        ("reward=shiny", "'shiny'"),
    ],
)
def test_bad_override_exits_non_zero_with_one_line_naming_it(override, needle, tmp_path):
    """A group option that does not exist, from the command line (Hydra's composition); bad
    values of existing keys are tests/training/test_bad_input.py's, in process."""
    proc = run_train([*TINY, override, f"hydra.run.dir={tmp_path}"])
    assert proc.returncode != 0
    err = proc.stderr.strip()
    assert needle in err and err.count("\n") == 0, err


def test_free_form_net_spec_builds_that_network(tmp_path):
    proc = run_train(
        [*TINY, "net=48x24", "algo.total_frames=64", "logger=none", f"hydra.run.dir={tmp_path}"]
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    weights = [v.shape for k, v in load(tmp_path)["actor"].items() if k.endswith("weight")]
    assert [s[0] for s in weights[:2]] == [48, 24]


def test_joblib_launcher_runs_two_jobs_in_parallel_processes(tmp_path, capsys):
    pytest.importorskip("hydra_plugins.hydra_joblib_launcher")
    proc = run_train(
        [
            "-m",
            "hydra/launcher=joblib",
            "hydra.launcher.n_jobs=2",
            *TINY,
            "algo.total_frames=64",
            "logger=none",
            "seed=3,4",
            f"hydra.sweep.dir={tmp_path}",
        ]
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    done = sorted(p.parent for p in tmp_path.rglob("metrics.json"))
    assert len(done) == 2
    seeds = sorted(
        ln.strip()
        for d in done
        for ln in (d / ".hydra" / "overrides.yaml").read_text().splitlines()
        if "seed=" in ln
    )
    assert seeds == ["- seed=3", "- seed=4"]
    # many overrides: the directory name is cut with a hash, never past the file-name limit
    assert all(len(d.name) <= 210 for d in done)
    # harv summarize reads the multirun: one row per run
    assert harv(["summarize", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "seed=3" in out and "seed=4" in out
    rows = (tmp_path / "summary.csv").read_text().strip().splitlines()
    assert len(rows) == 3  # header + two runs
    assert (tmp_path / "summary.md").exists()


def test_slurm_launcher_config_composes(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    proc = run_train(["hydra/launcher=slurm", "--cfg", "hydra", "--package", "hydra.launcher"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "SlurmLauncher" in proc.stdout and "timeout_min: 240" in proc.stdout


def test_sigint_writes_a_checkpoint_and_exits_cleanly(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    from .conftest import ROOT

    args = [
        *TINY,
        "algo.total_frames=64000",
        "checkpoint.every=1000",
        "eval.every=1000",
        "logger=none",
        f"hydra.run.dir={tmp_path}",
    ]
    proc = subprocess.Popen(
        [sys.executable, str(ROOT / "train.py"), *args],
        cwd=ROOT,
        env=os.environ | {"PYTHONWARNINGS": "ignore"},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # Wait until training is under way (the Hydra log file exists and some time has passed).
    deadline = time.time() + 120
    while time.time() < deadline and not (tmp_path / "train.log").exists():
        time.sleep(0.5)
    time.sleep(8)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err[-2000:]
    ck = load(tmp_path)
    # Stopped early: some batches done, far fewer than asked; the policy was exported too.
    assert 0 < ck["frames"] < 64000 and ck["frames"] % 64 == 0
    assert (tmp_path / "policy.pt").exists()


def test_exported_policy_loads_by_path_and_acts_within_bounds(tiny_run):
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from harv_torchrl.envs import HarvSpinEnv
    from harv_torchrl.policies.policy_io import load_policy

    policy, info = load_policy(tiny_run, name="policy.pt")
    assert info["frames"] == 128 and info["net_cfg"]["hidden"] == [256, 128]
    env = HarvSpinEnv(num_envs=3, reset_mode="upset", seed=1)
    td = env.reset()
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        a1 = policy(td.clone())["action"]
        a2 = policy(td.clone())["action"]
    assert torch.equal(a1, a2)  # deterministic mode
    low, high = env.action_spec.space.low, env.action_spec.space.high
    assert ((a1 >= low) & (a1 <= high)).all()


def test_loading_a_missing_policy_is_a_clear_error(tmp_path):
    from harv_torchrl.policies.checkpoint import CheckpointError
    from harv_torchrl.policies.policy_io import load_policy

    with pytest.raises(CheckpointError, match="no policy.pt"):
        load_policy(tmp_path)


def test_a_run_directory_means_its_best_policy_where_it_has_one(tiny_run, tmp_path):
    """``rl=<run dir>``, ``harv export <run dir>`` and a warm start read :func:`policy_file`:
    the run's ``best_policy.pt`` (its validation's choice) where there is one, else its
    ``policy.pt``; a file is read as it is, and ``name`` picks one."""
    import shutil

    from harv_torchrl.controllers import make_controller
    from harv_torchrl.policies.policy_io import load_policy, policy_file

    best = json.loads((tiny_run / "best_metrics.json").read_text())
    assert policy_file(tiny_run) == tiny_run / "best_policy.pt"
    assert policy_file(tiny_run, "policy.pt") == tiny_run / "policy.pt"
    assert policy_file(tiny_run / "policy.pt") == tiny_run / "policy.pt"
    _, info = load_policy(tiny_run)
    assert info["file"] == str(tiny_run / "best_policy.pt") and info["frames"] == best["frames"]
    ctrl = make_controller(f"rl={tiny_run}")
    assert ctrl.info["file"] == str(tiny_run / "best_policy.pt")
    # an export (or a run without evaluations) holds policy.pt alone
    only = tmp_path / "export"
    only.mkdir()
    shutil.copy(tiny_run / "policy.pt", only / "policy.pt")
    assert policy_file(only) == only / "policy.pt"
    assert load_policy(only)[1]["frames"] == 128


def test_seed_evaluation_ignores_training_only_env_options():
    from harv_torchrl.evaluation.scenarios import seed_env

    env = seed_env(
        {
            "stagger_start": True,
            "compile_plant": True,
            "max_seconds": 60.0,
            "param_spread": {"coef": 0.2, "mass": 0.2, "inertia": 0.2},
            "actuator": "rate_limited",
            "obs_noise": 1.0,
            "action_delay": 1,
        },
        seconds=90.0,
    )
    td = env.reset()
    # The full 90 s are flown (900 periods of 0.05 s by default), uncompiled, from the seed.
    assert td["time_limit"].item() == round(90.0 / env.control_period)
    assert env._plant_step.__name__ == "plant_step" and not env._plant_step.enabled
    # ... by the nominal aircraft, whatever the training env randomised
    assert torch.equal(td["params", "coef_scale"], torch.ones_like(td["params", "coef_scale"]))
    assert env.actuator == "ideal" and env.obs_noise == 0 and env.action_delay == 0


def test_the_final_seed_spin_evaluation_is_harv_evaluates_flight_of_policy_pt(tiny_run):
    """The trainer's seed-spin evaluation (the fast path, the observation normalised inside
    the policy) flies what ``harv evaluate`` flies with the exported ``policy.pt``."""
    from harv_torchrl.controllers import make_controller
    from harv_torchrl.evaluation.scenarios import seed_env
    from harv_torchrl.evaluation.simulate import simulate

    metrics = json.loads((tiny_run / "metrics.json").read_text())
    env_cfg = yaml.safe_load((tiny_run / "config.yaml").read_text())["env"]
    final = make_controller(f"rl={tiny_run / 'policy.pt'}")
    rec = simulate(seed_env(env_cfg, seconds=2.0), final)
    m = rec.metrics()
    for key in ("control_effort", "control_total_variation", "peak_rate_rad_s", "min_altitude_ft"):
        assert metrics[key] == pytest.approx(float(m[key][0]), rel=1e-5, abs=1e-5), key
    assert metrics["control_effort"] > 0


def test_a_best_kept_between_seed_spin_evaluations_is_recorded_with_its_own_flight(
    tmp_path, monkeypatch
):
    """A validation that keeps a new best on an iteration without a seed-spin evaluation flies
    the seed spin of that policy: ``best_metrics.json`` is not the last evaluated policy's."""
    from harv_torchrl.training.logging import RunLogger

    trainer = Trainer(_compose([*TINY, "logger=none"]), tmp_path)
    trainer.fit()  # a trained policy and observation normaliser, evaluated at 128 frames
    evals, log = trainer.evals, RunLogger("none", tmp_path)
    evals.best_score = None
    first = evals.log(log, 192, trainer._export, seed_spin=True, validation=True)
    with torch.no_grad():  # another policy, which flies the seed spin differently
        for p in trainer.actor.parameters():
            p.add_(0.5 * torch.randn_like(p))
    better = {k[len("validation_") :]: v for k, v in first.items() if k.startswith("validation_")}
    better |= {"success_rate": 1.0, "score": 0.0}
    monkeypatch.setattr(evals, "validation", lambda: better)  # this validation keeps it
    evals.log(log, 256, trainer._export, seed_spin=False, validation=True, last=first)
    best = json.loads((tmp_path / "best_metrics.json").read_text())
    own = evals.seed_spin(256, tag="check")
    assert best["frames"] == 256 and best["validation_score"] == 0.0
    assert best["control_total_variation"] == pytest.approx(own["control_total_variation"])
    assert best["control_total_variation"] != pytest.approx(first["control_total_variation"])
