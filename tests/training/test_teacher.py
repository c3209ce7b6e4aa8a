"""The DAgger warm start: after it the actor imitates its teacher (``algo=ppo_teacher``'s
``pare_smc``), its exploration scale is ``init_std``, and the first ``critic_warmup_iters`` PPO
iterations move only the critic."""

from __future__ import annotations

import math

import pytest
import torch
from hydra import compose, initialize_config_dir

from harv_torchrl import CONF_DIR
from harv_torchrl.checks import ConfigError
from harv_torchrl.controllers import make_controller
from harv_torchrl.training.teacher import mean_action, raw_observation
from harv_torchrl.training.trainer import Trainer

from .conftest import TINY

TEACHER = [
    "algo=ppo_teacher",
    "env.num_envs=16",
    "algo.frames_per_batch=64",
    "algo.total_frames=192",
    "algo.teacher.iterations=3",
    "algo.teacher.steps=12",
    "algo.teacher.minibatch_size=64",
    "algo.teacher.epochs=8",
    "algo.critic_warmup_iters=2",
    "eval.every=100",
    "eval.validation.n=0",
    "logger=none",
]


def _cfg(extra=()):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=[*TINY, *TEACHER, *extra])


def _teacher_gap(trainer, td) -> float:
    raw = raw_observation(td)
    teacher = make_controller(trainer.cfg.algo.teacher.name)
    target = teacher(td.clone(False).set("observation", raw))["action"]
    with torch.no_grad():
        mine = mean_action(trainer.actor, td["observation"])
    return float(((mine - target) ** 2).mean())


def test_warm_start_imitates_the_teacher_then_warms_up_the_critic_alone(tmp_path):
    trainer = Trainer(_cfg(), tmp_path)
    probe = trainer.env.reset()
    before = _teacher_gap(trainer, probe)
    snapshots = []

    def snap(stats):
        snapshots.append(
            (
                {k: v.clone() for k, v in trainer.actor.state_dict().items()},
                {k: v.clone() for k, v in trainer.critic.state_dict().items()},
                stats["losses/critic_only"],
            )
        )

    trainer.fit(callback=snap)
    assert trainer.teacher_stats["teacher/frames"] == 3 * 12 * 16
    after = _teacher_gap(trainer, trainer.env.reset())
    assert after < 0.5 * before, (before, after)
    # the exploration scale was reset to init_std (pre-tanh)
    scale = [v for k, v in trainer.actor.state_dict().items() if "scale" in k][0]
    # iterations 1-2 fit only the critic: the actor is the warm start's; iteration 3 moves it
    assert [s[2] for s in snapshots] == [1.0, 1.0, 0.0]
    (a1, c1, _), (a2, c2, _), (a3, _, _) = snapshots
    assert all(torch.equal(a1[k], a2[k]) for k in a1)
    assert not all(torch.equal(c1[k], c2[k]) for k in c1)
    assert not all(torch.equal(a2[k], a3[k]) for k in a2)
    assert torch.allclose(
        next(v for k, v in a1.items() if "scale" in k), torch.full_like(scale, math.log(0.2))
    )


def test_the_warm_start_imitates_the_teacher_its_options_build(tmp_path):
    # pare_smc with PARE's aileron with the spin (k_ail 1): at the spin handovers the two
    # teachers differ by full aileron (neutral by default), and the student learns the one asked for
    options = ["env.reset_mode=spin", "algo.teacher.options={pare:{k_ail:1.0}}"]
    trainer = Trainer(_cfg(options), tmp_path)
    trainer.fit()
    td = trainer.env.reset()
    raw = raw_observation(td)
    with torch.no_grad():
        aileron = mean_action(trainer.actor, td["observation"])[:, 1]
    asked, default = (
        make_controller("pare_smc", **kw)(td.clone(False).set("observation", raw))["action"][:, 1]
        for kw in ({"pare": {"k_ail": 1.0}}, {})
    )
    assert (asked - default).abs().min() > 0.3  # rad: the probe tells the two apart
    assert (aileron - asked).abs().mean() < 0.5 * (aileron - default).abs().mean()


@pytest.mark.parametrize(
    "override, match",
    [
        (
            "algo.teacher.options={pare:{k_foo:1}}",
            "algo.teacher.options=.*does not build pare_smc: .*unexpected keyword argument 'k_foo'",
        ),
        ("algo.teacher.options=3", "algo.teacher.options must be a mapping, got 3"),
        (
            "algo.teacher.options={pare:{k_ail:fast}}",
            r"algo.teacher.options.pare.k_ail must be a number, got 'fast'",
        ),
        (
            "algo.teacher.options={pare:{k_ail:nan}}",
            "algo.teacher.options.pare.k_ail must be finite, got nan",
        ),
        (
            "algo.teacher.options={pare:{r_sat:inf}}",
            "algo.teacher.options.pare.r_sat must be finite, got inf",
        ),
        (
            "algo.teacher.options={pare:{k_ail:true}}",
            "algo.teacher.options.pare.k_ail must be a number, got True",
        ),
        (
            "algo.teacher.options={omega_spin:1e400}",
            "algo.teacher.options.omega_spin must be finite, got inf",
        ),
        (
            "algo.teacher.options={pare:{k_ail:100000000000000000000000}}",
            "algo.teacher.options=.*does not build pare_smc",
        ),
        (
            "algo.teacher.options={smc:{model:exact}}",
            "algo.teacher.options=.*does not build pare_smc: .*model='exact'",
        ),
        (
            ("algo.teacher.name=null", "algo.teacher.options={pare:{k_ail:1}}"),
            "algo.teacher.options=.*needs a teacher: set algo.teacher.name",
        ),
        ("algo.teacher.name=lqr", "algo.teacher.name='lqr' is not one of smc, pare, pare_smc"),
        ("algo.teacher.iterations=0", r"algo.teacher.iterations must be in \[1, 10000\], got 0"),
        ("algo.teacher.beta_end=2", r"algo.teacher.beta_end must be in \[0, 1\], got 2"),
    ],
)
def test_bad_teacher_settings_are_named(tmp_path, override, match):
    overrides = [override] if isinstance(override, str) else list(override)
    with pytest.raises(ConfigError, match=match):
        Trainer(_cfg(overrides), tmp_path)
