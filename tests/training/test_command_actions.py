"""``net.action=rate`` and ``net.action=position_observed`` end to end in a tiny config: the
default warm start (for rates, its teacher's positions turned into rates) and PPO train such a
policy; its files load as a controller that flies any position env (a rate policy with
rate-bounded commands); it exports with its command inputs (and rate outputs); a trained actor
in its env flies as its file does in a position env; and tools that fly position policies
refuse it in one line."""

from __future__ import annotations

import json

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from harv_torchrl.controllers import make_controller
from harv_torchrl.controllers.rl import RLController
from harv_torchrl.evaluation.scenarios import seed_env
from harv_torchrl.evaluation.simulate import simulate
from harv_torchrl.policies.checkpoint import CheckpointError
from harv_torchrl.policies.networks import make_actor_critic
from harv_torchrl.policies.policy_io import export_policy, find_obs_norm
from harv_torchrl.training.builders import make_base_env, make_env
from harv_torchrl.training.export import export
from harv_torchrl.training.finetune import finetune
from harv_torchrl.training.teacher import teacher_label
from harv_torchrl.transforms.surface_rate import find_command_transform, limits, rate_label

from .conftest import TINY, run_train

MODES = ("rate", "position_observed")


def _train(tmp_path_factory, action):
    run_dir = tmp_path_factory.mktemp(f"{action}_run")
    proc = run_train([*TINY, f"net.action={action}", f"hydra.run.dir={run_dir}"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    (run_dir / "stdout.txt").write_text(proc.stdout + proc.stderr)
    return run_dir


@pytest.fixture(scope="module")
def rate_run(tmp_path_factory):
    return _train(tmp_path_factory, "rate")


@pytest.fixture(scope="module")
def observed_run(tmp_path_factory):
    return _train(tmp_path_factory, "position_observed")


@pytest.fixture(params=MODES)
def mode_run(request):
    return request.param, request.getfixturevalue(
        "rate_run" if request.param == "rate" else "observed_run"
    )


def test_a_run_trains_and_writes_its_policy(mode_run):
    action, run = mode_run
    log = (run / "stdout.txt").read_text()
    assert "teacher pare_smc" in log  # the default warm start ran (on rate labels for rates)
    saved = torch.load(run / "policy.pt", weights_only=True)
    assert saved["net_cfg"]["action"] == action
    assert saved["obs_loc"].shape == (14,)  # the eleven entries and the three commands
    metrics = json.loads((run / "best_metrics.json").read_text())
    assert metrics["frames"] > 0 and "control_total_variation" in metrics
    # the validation split flew it (through the same transform, before the frozen normaliser)
    assert metrics["validation_success_rate"] >= 0 and "validation_score" in metrics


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


def test_an_observed_command_policy_flies_and_exports_positions(observed_run, tmp_path):
    ctrl = make_controller(f"rl={observed_run}")
    assert ctrl.action == "position_observed" and ctrl.n_obs == 11
    env = seed_env({"control_period": 0.1}, seconds=4.0)
    rec = simulate(env, ctrl, seconds=4.0)
    u = rec.surfaces[0, rec.alive[0]]
    lim = limits(dtype=u.dtype)
    assert bool(((u >= lim["lo"] - 1e-6) & (u <= lim["hi"] + 1e-6)).all())
    assert float((u[1:] - u[:-1]).abs().sum()) > 0
    path = export(observed_run, "torchscript", tmp_path / "p.torchscript.pt")
    extra = {"metadata.json": ""}
    module = torch.jit.load(str(path), _extra_files=extra)
    meta = json.loads(extra["metadata.json"])
    assert len(meta["observation"]) == 14 and meta["observation"][-1].startswith("dr_cmd")
    assert meta["action"] == ["de rad", "da rad", "dr rad"] and "rate_limits_rad_s" not in meta
    x = torch.zeros(8, 14) + torch.linspace(-1, 1, 8)[:, None]
    with torch.no_grad():
        a = module(x)
        x[:, 11:] = -x[:, 11:]
        b = module(x)
    assert bool(((a >= lim["lo"] - 1e-6) & (a <= lim["hi"] + 1e-6)).all())
    assert not torch.allclose(a, b)  # the last command is an input it reads


@pytest.mark.parametrize("action", MODES)
def test_a_trained_actor_flies_its_env_as_its_file_flies_a_position_env(action, tmp_path):
    """The training env (transform, normaliser) with the actor, and a plain position env with
    the controller read back from the actor's policy file: the same commands and states, with
    a delayed actuator and a partial reset's mix of rows."""
    torch.manual_seed(0)
    env_cfg = {"num_envs": 3, "reset_mode": "upset", "control_period": 0.1, "action_delay": 1}
    env_cfg |= {"max_seconds": 0.8, "stagger_start": True}  # first episodes of 1-8 periods
    env = make_env(env_cfg, {"name": "pbrs"}, gamma=0.99, seed=1, action=action)
    net = {"hidden": [16, 16], "action": action}
    actor, _ = make_actor_critic(net, env)
    with torch.no_grad():
        for p in actor.parameters():
            p.add_(torch.randn_like(p) * 0.5)
    td = env.reset()
    for _ in range(10):  # normaliser statistics
        _, td = env.step_and_maybe_reset(actor(td))
    find_obs_norm(env).freeze()
    export_policy(tmp_path, actor, env, "x: 1\n", net, env_cfg, 100)
    ctrl = RLController(path=tmp_path / "policy.pt")
    # a fresh training env of seed 7 with those statistics, beside a fresh position env
    stats = find_obs_norm(env).state_dict()
    env = make_env(env_cfg, {"name": "pbrs"}, gamma=0.99, seed=7, action=action)
    find_obs_norm(env).load_state_dict(stats)
    find_obs_norm(env).freeze()
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        inside = env.rollout(15, actor, break_when_any_done=False)
    outside = make_base_env(env_cfg, seed=7).rollout(15, ctrl, break_when_any_done=False)
    done = inside["next", "done"].squeeze(-1)
    assert bool((done.any(0) & ~done.all(0)).any())  # a step where some rows reset, not all
    got, want = outside["next", "applied_action"], inside["next", "applied_action"]
    assert torch.allclose(got, want, atol=1e-6)
    assert torch.allclose(outside["next", "plant_state"], inside["next", "plant_state"])
    assert float((want - inside["prev_action"]).abs().max()) > 0.01  # the commands move


def test_the_teachers_label_is_the_rate_to_its_command():
    """The warm start's labels in a rate env: the teacher reads the eleven entries, the student
    the fourteen, and flying a label reaches the teacher's command wherever it is in reach."""
    cfg = {"num_envs": 8, "reset_mode": "upset", "control_period": 0.1}
    env = make_env(cfg, {"name": "pbrs"}, gamma=0.99,
                   seed=2, action="rate", normalize=False)  # fmt: skip
    command = find_command_transform(env)
    teacher = make_controller("smc")
    td = env.reset()
    for _ in range(3):
        td = env.step(env.rand_action(td))["next"]
    lim = limits()
    cmd = teacher(td.clone(False).set("observation", td["observation"][:, :11]))["action"]
    # half the aircraft within a period's reach of the (bang-bang) teacher's command
    near = (cmd - 0.5 * lim["rate"] * 0.1 * cmd.sign()).clamp(lim["lo"], lim["hi"])
    td["prev_action"][:4] = near[:4]
    raw, label = teacher_label(teacher, td, command=command)
    assert raw.shape == (8, 14) and torch.allclose(raw[:, 11:], td["prev_action"] / lim["u_max"])
    assert torch.allclose(label, rate_label(cmd, td["prev_action"], 0.1, lim))
    flown = env.step(td.clone().set("action", label))["next", "applied_action"]
    reach = (cmd - td["prev_action"]).abs() <= lim["rate"] * 0.1
    assert bool(reach.any()) and bool((~reach).any())
    assert torch.allclose(flown[reach], cmd[reach], atol=1e-6)
    assert bool((flown[~reach] != cmd[~reach]).all())  # the rest moved at the rate limit


def test_the_teachers_label_is_its_command_beside_the_last_one():
    cfg = {"num_envs": 4, "reset_mode": "upset", "control_period": 0.1}
    env = make_env(cfg, {"name": "pbrs"}, gamma=0.99,
                   seed=2, action="position_observed", normalize=False)  # fmt: skip
    teacher = make_controller("smc")
    td = env.reset()
    for _ in range(3):
        td = env.step(env.rand_action(td))["next"]
    raw, label = teacher_label(teacher, td, command=find_command_transform(env))
    cmd = teacher(td.clone(False).set("observation", td["observation"][:, :11]))["action"]
    assert torch.equal(label, cmd)
    assert raw.shape == (4, 14) and torch.equal(raw, td["observation"])


def test_resuming_a_rate_run_as_another_action_is_one_line(rate_run, tmp_path, capsys):
    """``rate`` and ``position_observed`` networks have one shape: the saved config tells."""
    from hydra import compose, initialize_config_dir

    from harv_torchrl import CONF_DIR
    from harv_torchrl.training import main_entry

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[*TINY, "net.action=position_observed", f"resume={rate_run}"],
        )
    code, _ = main_entry(cfg, tmp_path / "run")
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0
    assert err == (
        f"train.py: error: checkpoint '{rate_run}' was trained with net.action=rate "
        "net.rate_scale=1.0, this run has net.action=position_observed: resume with the net it "
        "was trained with"
    )


def test_tools_that_fly_position_policies_refuse_it(mode_run, tmp_path):
    action, run = mode_run
    want = rf"harv finetune flies net.action=position policies; .* net.action={action}"
    with pytest.raises(CheckpointError, match=want):
        finetune(str(run), out=tmp_path / "ft", steps=1, aircraft=1, validate=False)
