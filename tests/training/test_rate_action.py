"""``net.action=rate`` end to end in a tiny config: the default warm start (its teacher's positions
turned into rates) and PPO train a rate policy; its files load as a controller that flies any
position env with rate-bounded commands; it exports with its command inputs and rate outputs; and
tools that fly position policies refuse it in one line."""

from __future__ import annotations

import json

import pytest
import torch

from harv_torchrl.controllers import make_controller
from harv_torchrl.evaluation.scenarios import seed_env
from harv_torchrl.evaluation.simulate import simulate
from harv_torchrl.policies.checkpoint import CheckpointError
from harv_torchrl.training.export import export
from harv_torchrl.training.finetune import finetune
from harv_torchrl.transforms.surface_rate import limits

from .conftest import TINY, run_train


@pytest.fixture(scope="module")
def rate_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("rate_run")
    proc = run_train([*TINY, "net.action=rate", f"hydra.run.dir={run_dir}"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    (run_dir / "stdout.txt").write_text(proc.stdout + proc.stderr)
    return run_dir


def test_a_rate_run_trains_and_writes_a_rate_policy(rate_run):
    log = (rate_run / "stdout.txt").read_text()
    assert "teacher pare_smc" in log  # the default warm start ran on rate labels
    saved = torch.load(rate_run / "policy.pt", weights_only=True)
    assert saved["net_cfg"]["action"] == "rate"
    assert saved["obs_loc"].shape == (14,)  # the eleven entries and the three commands
    metrics = json.loads((rate_run / "best_metrics.json").read_text())
    assert metrics["frames"] > 0 and "control_total_variation" in metrics


def test_its_controller_flies_a_position_env_with_rate_bounded_commands(rate_run):
    ctrl = make_controller(f"rl={rate_run}")
    assert ctrl.action == "rate" and ctrl.n_obs == 11 and ctrl.control_period == 0.1
    env = seed_env({"control_period": 0.1}, seconds=4.0)
    rec = simulate(env, ctrl, seconds=4.0)
    u = rec.surfaces[0, rec.alive[0]]  # ideal surfaces: the commands, one a control period
    lim = limits(dtype=u.dtype)
    assert bool(((u >= lim["lo"] - 1e-6) & (u <= lim["hi"] + 1e-6)).all())
    steps = (u[1:] - u[:-1]).abs()
    assert bool((steps <= lim["rate"] * 0.1 + 1e-5).all())
    assert float(steps.sum()) > 0  # it moves the surfaces


def test_it_exports_with_its_commands_as_inputs_and_rates_as_outputs(rate_run, tmp_path):
    path = export(rate_run, "torchscript", tmp_path / "p.torchscript.pt")
    extra = {"metadata.json": ""}
    module = torch.jit.load(str(path), _extra_files=extra)
    meta = json.loads(extra["metadata.json"])
    assert len(meta["observation"]) == 14 and meta["observation"][-1].startswith("dr_cmd")
    assert meta["action"] == ["de_rate rad/s", "da_rate rad/s", "dr_rate rad/s"]
    assert meta["rate_limits_rad_s"] == pytest.approx(limits()["rate"].tolist())
    with torch.no_grad():
        a = module(torch.zeros(8, 14) + torch.linspace(-1, 1, 8)[:, None])
    assert a.shape == (8, 3) and bool((a.abs() <= limits()["rate"] + 1e-6).all())


def test_tools_that_fly_position_policies_refuse_it(rate_run, tmp_path):
    with pytest.raises(CheckpointError, match=r"harv finetune flies position policies; .* rates"):
        finetune(str(rate_run), out=tmp_path / "ft", steps=1, aircraft=1, validate=False)
