"""Training with the throttle option end to end (the env side is in tests/envs/test_throttle.py)."""

from __future__ import annotations

import json

from hydra import compose, initialize_config_dir

from harv_torchrl import CONF_DIR
from harv_torchrl.controllers import make_controller
from harv_torchrl.evaluation.report import run_evaluation
from harv_torchrl.training.trainer import Trainer

from .conftest import ROOT, TINY


def test_a_throttle_policy_trains_exports_and_is_benchmarked_with_the_procedure(tmp_path):
    """A tiny env.throttle=true run (teacher = SMC + the procedure): its policy commands 4
    actions; harv evaluate flies it beside the SMC, which gets the procedure, and reports the
    bottom of the pull-out."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[*TINY, "env.throttle=true", "logger=none"])
    Trainer(cfg, tmp_path / "run").fit()
    ctrl = make_controller(f"rl={tmp_path / 'run'}")
    assert ctrl.info["env_cfg"]["throttle"] is True
    # beside it the SMC and the shipped (surface-only) generalist, both with the procedure
    shipped = ROOT / "docs" / "policies" / "generalist"
    result = run_evaluation(
        ["smc", f"rl={tmp_path / 'run'}", f"rl={shipped}"],
        tmp_path / "eval",
        seconds=4.0,
        scenarios=["departures"],
        n=2,
        progress=False,
    )
    meta = json.loads((tmp_path / "eval" / "departures.json").read_text())
    assert meta["throttle"] is True
    assert len(result["departures"]["controllers"]) == 3
    for s in result["departures"]["controllers"].values():
        assert {"levelled_off", "pullout_altitude_lost_ft"} <= set(s)
    assert "bottom of pull-out" in (tmp_path / "eval" / "departures.md").read_text()
