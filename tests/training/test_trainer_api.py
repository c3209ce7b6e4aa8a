"""The Trainer from Python: per-iteration callback and history, timing breakdown."""

from __future__ import annotations

from hydra import compose, initialize_config_dir

from harv_torchrl import CONF_DIR
from harv_torchrl.training.trainer import Trainer

from .conftest import TINY


def test_fit_calls_back_each_iteration_with_its_scalars_and_timings(tmp_path):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[*TINY, "algo.total_frames=192", "eval.every=2", "logger=none"],
        )
    seen = []
    trainer = Trainer(cfg, tmp_path)
    metrics = trainer.fit(callback=seen.append)
    assert [s["charts/frames"] for s in seen] == [64, 128, 192]
    assert seen == trainer.history
    for s in seen:
        assert s["time/collect_s"] > 0 and s["time/update_s"] > 0
    # only the evaluating iteration has an eval time and the eval result
    assert ["time/eval_s" in s for s in seen] == [False, True, False]
    assert seen[1]["eval/recovered"] in (0.0, 1.0)
    assert seen[-1]["time/elapsed_s"] >= seen[0]["time/elapsed_s"]
    assert "recovered" in metrics and trainer.frames == 192


def test_a_key_added_later_as_null_does_not_make_an_older_config_differ():
    from harv_torchrl.training.run_dir import config_diff

    old = {"algo": {"lr": 3e-4, "teacher": {"name": "pare_smc"}}}
    new = {"algo": {"lr": 3e-4, "teacher": {"name": "pare_smc", "options": None}}}
    assert config_diff(old, new) == []
    new["algo"]["teacher"]["options"] = {"pare": {"k_ail": 1}}
    assert config_diff(old, new) == ["algo.teacher.options.pare.k_ail"]
    assert config_diff(old, {"algo": {"lr": 1e-4, "teacher": {"name": None}}}) == [
        "algo.lr",
        "algo.teacher.name",
    ]


def test_a_new_best_is_checkpointed_with_its_score_before_the_next_interval(tmp_path):
    """A crash right after an evaluation keeps a policy leaves a checkpoint with that score,
    though the checkpoint interval is far off: ``best_policy.pt`` never gets ahead of the
    score a resume reads."""
    from harv_torchrl.policies.checkpoint import load

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                *TINY,
                "algo.total_frames=640",
                "eval.every=1",
                "checkpoint.every=1000",
                "logger=none",
            ],
        )

    class Crash(Exception):
        pass

    trainer = Trainer(cfg, tmp_path)

    def crash(stats):
        if trainer.evals.best_score is not None:  # the first validation keeps its policy
            raise Crash

    try:
        trainer.fit(callback=crash)
    except Crash:
        pass
    saved = load(tmp_path / "checkpoint.pt")
    assert saved["frames"] == 128 and (tmp_path / "best_policy.pt").is_file()
    assert saved["best"] is not None
    assert tuple(saved["best"]["score"]) == tuple(trainer.evals.best_score)
