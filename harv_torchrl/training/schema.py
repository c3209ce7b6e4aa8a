"""The typed schema of ``train.py``'s configuration: every key of every group and nested block,
its type, range, choices and default, and the cross-field rules, written once here.

:func:`validate_config` checks a composed config before any work and returns it as plain,
completed dicts (:class:`Checked`); the :class:`~.trainer.Trainer` calls it once per run. The
net group's schema is :data:`~harv_torchrl.policies.networks.NET` (beside the networks it
builds, which a policy file is checked against too); the env group is the
:class:`~harv_torchrl.envs.EnvOptions` dataclass (its own fields and
:data:`~harv_torchrl.envs.options.LIMITS`); the reward group is a list of transforms, each
checked by building it (:func:`~.builders.reward_stack`). Every error is a
:class:`~harv_torchrl.checks.ConfigError` of one line naming the key, the bad value and what is
allowed; ``train.py`` prints it and exits 2.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ..checks import (
    THREADS,
    ConfigError,
    Field,
    Schema,
    check_block,
    check_value,
    plain,
    require,
)
from ..policies.networks import CRITIC_INPUTS, validate_net
from .logging import LOGGERS, RunLogger

#: ``algo.behaviour_log_prob``: which log-probability PPO's ratio divides by (the collector's,
#: recomputed by the loss's own path, or recomputed with unscorable frames given no gradient).
BEHAVIOUR_LOG_PROB: tuple[str, ...] = ("collected", "rescored", "drop_unscorable")
#: ``algo.teacher.name``: the warm start's controllers (``null``: no warm start).
TEACHERS: tuple[str, ...] = ("smc", "pare", "pare_smc")

_NUM, _INT = "num", "int"


def _num(lo=None, hi=None, lo_open=False, **kw) -> Field:
    return Field(_NUM, lo, hi, lo_open, **kw)


def _int(lo=None, hi=None, **kw) -> Field:
    return Field(_INT, lo, hi, **kw)


TEACHER: Schema = {
    "name": Field("str", choices=TEACHERS, null=True, default=None),
    "iterations": _int(1, 10_000, default=8),
    "steps": _int(1, 100_000, default=64),
    "epochs": _int(1, 1_000, default=4),
    "minibatch_size": _int(1, 10_000_000, default=4096),
    "lr": _num(0, 1, True, default=1.0e-3),
    "beta_end": _num(0, 1, default=0.0),
    "init_std": _num(0, 100, True, default=0.2),
    "max_samples": _int(1, 100_000_000, default=1_000_000),
    "options": Field("any", null=True, default=None),
}
APG: Schema = {
    "horizon": _int(1, 10_000, default=16),
    "critic_lr": _num(0, 1, True, default=1.0e-3),
    "critic_epochs": _int(1, 1_000, default=4),
    "lmbda": _num(0, 1, default=0.95),
    "norm_warmup_steps": _int(0, 1_000_000, default=40),
}
SMOOTHNESS: Schema = {
    "temporal": _num(0, 100, default=0.0),
    "spatial": _num(0, 100, default=0.0),
    "sigma": _num(0, 10, True, default=0.05),
    "warm_start": Field("bool", default=False),
}
DEMOS: Schema = {
    "n": _int(0, 4096, default=0),
    "seed": _int(0, 2**31 - 1, default=0),
    "warm": Field("str", default="smc"),
    "iterations": _int(0, 100_000, default=150),
    "seconds": _num(0, 600, True, default=90.0),
    "tail_s": _num(0, 600, default=5.0),
    "weight": _num(0, 1e6, default=1.0),
    "decay": _num(0, 1, default=1.0),
    "minibatch_size": _int(1, 10_000_000, default=1024),
    "warm_start": Field("bool", default=True),
    "compile": Field("bool", default=True),
    "store": Field("str", null=True, default=None),
    "visited": Field("str", null=True, default=None),
    "resets": _num(0, 1, default=0.0),
}
#: ``algo.exploration``: colored noise for PPO's collection (:mod:`.colored_noise`); the
#: color is the spectrum's exponent (0 white, TorchRL's own sampling; 1 pink), the horizon the
#: block of control periods each sequence is drawn for.
EXPLORATION: Schema = {
    "color": _num(0, 4, default=0.0),
    "horizon": _int(2, 10_000, default=1024),  # training episodes are 600 periods by default
}
ALGO: Schema = {
    "name": Field("str", null=True, default=None),
    "lr": _num(0, 1, True),
    "lr_schedule": Field("str", choices=("constant", "linear"), default="constant"),
    "gamma": _num(0, 1, True),
    "gae_lambda": _num(0, 1),
    "clip_epsilon": _num(0, 10, True),
    "epochs": _int(1, 1_000),
    "minibatch_size": _int(1, 100_000_000),
    "entropy_coeff": _num(0, 100),
    "critic_coeff": _num(0, 100),
    "loss_critic_type": Field("str", choices=("l1", "l2", "smooth_l1"), default="smooth_l1"),
    "max_grad_norm": _num(0, 1e6, True),
    "behaviour_log_prob": Field("str", choices=BEHAVIOUR_LOG_PROB, default="collected"),
    "frames_per_batch": _int(1, 100_000_000),
    "total_frames": _int(1, 10_000_000_000),
    "smoothness": SMOOTHNESS,
    "critic_input": Field("str", choices=CRITIC_INPUTS, default="observation"),
    "teacher": TEACHER,
    "demos": DEMOS,
    "exploration": EXPLORATION,
    "critic_warmup_iters": _int(0, 1_000_000, default=0),
    "apg": APG,
}
VALIDATION: Schema = {
    "n": _int(0, 20_000, default=0),
    "spins": _int(0, 20_000, default=0),
    "every": _int(1, None, default=20),
    "seconds": _num(0, 600, True, default=60.0),
    "smoothness": _num(0, 100, default=0.0),
    "tv_allowance": _num(0, 1e6, True, default=10.0),
}
EVAL: Schema = {
    "every": _int(1, None),
    "seconds": _num(0, 600, True),
    "stop_when_recovered": Field("bool", default=False),
    "validation": VALIDATION,
}
TOP: Schema = {
    "seed": _int(0, 2**63 - 1),
    "device": Field("str", default="cpu"),
    "threads": THREADS,
    "progress": Field("bool", default=True),
    "resume": Field("any", null=True, default=None),
    "eval": EVAL,
    "checkpoint": {"every": _int(1, None)},
}
#: The class ``cfg.logger`` builds unless its ``_target_`` names another.
RUN_LOGGER = "harv_torchrl.training.logging.RunLogger"
#: ``cfg.logger`` for :class:`~.logging.RunLogger` (another ``_target_`` checks its own arguments).
LOGGER: Schema = {
    "_target_": Field("str", default=RUN_LOGGER),
    "backend": Field("str", choices=LOGGERS),
}
#: The groups that are not :data:`TOP` blocks: checked by their own code.
GROUPS: tuple[str, ...] = ("env", "reward", "net", "algo", "logger")


def validate_algo(algo: Mapping) -> dict:
    """``cfg.algo`` checked against :data:`ALGO` and completed, as a plain dict, with its
    cross-field rule (the minibatch within the batch)."""
    a = check_block("algo.", plain(algo), ALGO, error=ConfigError)
    require(
        a["minibatch_size"] <= a["frames_per_batch"],
        f"algo.minibatch_size {a['minibatch_size']} exceeds frames_per_batch "
        f"{a['frames_per_batch']}",
    )
    check_teacher_options(a["teacher"])
    return a


def _leaves(node: Mapping, path: str):
    """``(dotted key, value)`` of every non-mapping entry of a nested mapping."""
    for key, value in node.items():
        if isinstance(value, Mapping):
            yield from _leaves(value, f"{path}.{key}")
        else:
            yield f"{path}.{key}", value


def check_teacher_options(teacher: Mapping) -> None:
    """``algo.teacher.options``, keyword arguments of the teacher controller's constructor
    (e.g. ``{pare: {k_ail: 3}}`` for ``pare_smc``): every value a finite number (the SMC's
    ``model`` a name), and the whole a controller that builds and flies one step from the seed
    handover to finite surface commands; else one :class:`ConfigError` line naming the key."""
    options = teacher.get("options")
    if options is None:
        return
    where = "algo.teacher.options"
    require(isinstance(options, Mapping), f"{where} must be a mapping, got {options!r}")
    require(
        teacher.get("name") is not None,
        f"{where}={options!r} needs a teacher: set algo.teacher.name to one of "
        f"{', '.join(TEACHERS)}",
    )
    for key, value in _leaves(options, where):
        if key.rsplit(".", 1)[-1] == "model":  # the SMC's model: a name, checked by the SMC
            continue
        check_value(key, value, _NUM, error=ConfigError)
    import torch

    from ..controllers import make_controller
    from ..envs import HarvSpinEnv

    try:  # built and flown for one step from the seed handover
        action = make_controller(teacher["name"], **options)(HarvSpinEnv(num_envs=1).reset())
        action = action["action"]
    except (TypeError, ValueError, RuntimeError, ArithmeticError) as err:
        raise ConfigError(f"{where}={options!r} does not build {teacher['name']}: {err}") from None
    require(
        bool(torch.isfinite(action).all()),
        f"{where}={options!r}: {teacher['name']} commands non-finite surfaces at the seed handover",
    )


def validate_teacher(block: Mapping | None) -> dict | None:
    """``algo.teacher`` checked against :data:`TEACHER`; ``None`` when its name is null."""
    t = check_block("algo.teacher.", plain(block), TEACHER, error=ConfigError)
    check_teacher_options(t)
    return t if t["name"] is not None else None


def validate_apg(block: Mapping | None) -> dict:
    """``algo.apg`` checked against :data:`APG` and completed."""
    return check_block("algo.apg.", plain(block), APG, error=ConfigError)


def validate_smoothness(block: Mapping | None) -> dict:
    """``algo.smoothness`` checked against :data:`SMOOTHNESS` and completed."""
    return check_block("algo.smoothness.", plain(block), SMOOTHNESS, error=ConfigError)


def validate_exploration(block: Mapping | None) -> dict:
    """``algo.exploration`` checked against :data:`EXPLORATION` and completed."""
    return check_block("algo.exploration.", plain(block), EXPLORATION, error=ConfigError)


def validate_demos(block: Mapping | None) -> dict:
    """``algo.demos`` checked against :data:`DEMOS` and completed."""
    return check_block("algo.demos.", plain(block), DEMOS, error=ConfigError)


#: The optimiser's knot period (s): ``algo.demos`` imitates one pair a knot, so the policy's
#: control period must be this.
KNOT_PERIOD: float = 0.1


def check_demos_fit(recurrent, throttle: bool, control_period: float) -> None:
    """Refuse ``algo.demos`` (``n > 0``) for what its demonstrations cannot teach: a recurrent
    net, the throttle, or a control period other than the optimiser's knots. Raises a
    :class:`ConfigError` that says to set ``algo.demos.n=0``."""
    require(
        not recurrent,
        "algo.demos teaches MLP policies only (net.recurrent must be null); with a recurrent "
        "net set algo.demos.n=0",
    )
    require(
        not throttle,
        "algo.demos: the best-known recoveries fly the surfaces at idle thrust; with "
        "env.throttle=true set algo.demos.n=0",
    )
    require(
        abs(float(control_period) - KNOT_PERIOD) <= 1e-9,
        f"algo.demos: the best-known histories have {KNOT_PERIOD} s knots and are imitated one "
        f"pair a knot; env.control_period={control_period} must be {KNOT_PERIOD} (or set "
        "algo.demos.n=0)",
    )


def validate_logger(logger: Mapping) -> dict:
    """``cfg.logger``: its ``_target_`` importable and, for :class:`~.logging.RunLogger`, checked
    against :data:`LOGGER`, before any run directory is written."""
    from hydra.utils import get_class

    cfg = plain(logger)
    target = cfg.get("_target_", RUN_LOGGER)
    try:
        cls = get_class(target)
    except Exception:
        raise ConfigError(f"logger._target_ {target!r} is not an importable class") from None
    return check_block("logger.", cfg, LOGGER, error=ConfigError) if cls is RunLogger else cfg


def check_frames_per_batch(frames_per_batch: int, num_envs: int) -> None:
    """A batch is whole steps of every aircraft: ``algo.frames_per_batch`` a multiple of
    ``env.num_envs`` (:func:`validate_config`, and the collector it builds)."""
    require(
        frames_per_batch % num_envs == 0,
        f"algo.frames_per_batch={frames_per_batch} must be a multiple of env.num_envs={num_envs}",
    )


def validate_device(device: str) -> str:
    require(
        device in ("cpu", "cuda") or (device.startswith("cuda:") and device[5:].isdigit()),
        f"device {device!r} is not cpu, cuda or cuda:N",
    )
    return device


@dataclass(frozen=True)
class Checked:
    """A composed config, checked: the top level (with ``eval`` and ``checkpoint``) and each
    group as plain, completed dicts; ``env`` the built :class:`~harv_torchrl.envs.EnvOptions`."""

    top: dict
    algo: dict
    net: dict
    env: object


def validate_config(cfg) -> Checked:
    """Check the whole composed ``cfg`` (module docstring); the first bad key raises
    :class:`ConfigError`."""
    from omegaconf import OmegaConf

    from ..envs.config import EnvConfigError, options_from_config
    from .builders import reward_stack

    try:
        OmegaConf.resolve(cfg)
    except Exception as err:  # an interpolation that does not resolve
        raise ConfigError(f"config does not resolve: {err}") from None
    whole = plain(cfg)
    missing = [g for g in GROUPS if g not in whole]
    require(not missing, f"the config has no {missing[0] if missing else ''} group")
    top = check_block(
        "", {k: v for k, v in whole.items() if k not in GROUPS}, TOP, error=ConfigError
    )
    validate_device(str(top["device"]))
    algo = validate_algo(whole["algo"])
    net = validate_net(whole["net"])
    if algo["name"] == "apg":  # (smoothness needs an MLP too: Smoothness checks its actor)
        smooth = algo["smoothness"]["temporal"] > 0 or algo["smoothness"]["spatial"] > 0
        require(
            net["recurrent"] is None,
            "algo=apg trains MLP policies only (net.recurrent must be null)",
        )
        require(
            algo["demos"]["n"] == 0,
            "algo.demos applies to PPO and the warm start, not algo=apg; set algo.demos.n=0",
        )
        require(
            algo["exploration"]["color"] == 0,
            "algo.exploration is PPO's collection noise, not algo=apg's; set "
            "algo.exploration.color=0",
        )
        require(
            not smooth,
            "algo.smoothness applies to PPO and the warm start, not algo=apg; set its "
            "temporal and spatial to 0",
        )
    try:  # the env's structured config validates its own fields (EnvOptions)
        env = options_from_config(whole["env"])
    except EnvConfigError as err:
        raise ConfigError(str(err)) from None
    check_frames_per_batch(algo["frames_per_batch"], env.num_envs)
    require(
        net["action"] == "position" or not env.throttle,
        f"net.action={net['action']} observes or commands the three surfaces only; "
        "env.throttle=true adds a throttle action it does not cover (set net.action=position "
        "or env.throttle=false)",
    )
    require(
        algo["exploration"]["color"] == 0 or net["recurrent"] is None,
        "algo.exploration.color > 0 supports MLP policies only (net.recurrent must be null)",
    )
    if algo["demos"]["n"] > 0:  # before any env, bank or bound is built
        check_demos_fit(net["recurrent"], env.throttle, env.control_period)
    reward_stack(whole["reward"], gamma=algo["gamma"])  # each entry's class checks its arguments
    validate_logger(whole["logger"])
    return Checked(top=top, algo=algo, net=net, env=env)


__all__ = [
    "ALGO",
    "APG",
    "BEHAVIOUR_LOG_PROB",
    "DEMOS",
    "EVAL",
    "EXPLORATION",
    "SMOOTHNESS",
    "TEACHER",
    "TEACHERS",
    "LOGGER",
    "TOP",
    "Checked",
    "KNOT_PERIOD",
    "check_demos_fit",
    "check_frames_per_batch",
    "validate_algo",
    "validate_apg",
    "validate_config",
    "validate_demos",
    "validate_exploration",
    "validate_logger",
    "validate_smoothness",
    "validate_teacher",
]
