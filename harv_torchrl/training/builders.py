"""Builders of the training pipeline, each usable on its own from Python.

``make_env`` -> TransformedEnv(HarvSpinEnv, reward transforms + observation norm + episode stats);
``make_loss`` -> ``ClipPPOLoss`` and ``GAE``; ``make_collector``; ``make_optimizer``;
``make_logger``. Each takes the matching Hydra config node (``cfg.env``, ``cfg.algo``,
``cfg.logger``) or a plain dict. The networks (``make_actor_critic``, ``recurrent_transforms``,
``Stateful``, ...) live in :mod:`.networks` and are re-exported here.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torchrl.collectors import Collector
from torchrl.envs import Compose, RewardSum, StepCounter, TransformedEnv
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from ..checks import Limit, check_value, plain
from ..envs import EnvConfigError, HarvSpinEnv, env_from_config
from ..transforms import observation_norm
from .errors import ConfigError, require
from .networks import (
    ACTIVATIONS,
    CRITIC_INPUTS,
    NET_SPEC,  # noqa: F401  (re-exported: overrides.py reads it from here)
    RECURRENT_CELLS,
    SoftBound,
    Stateful,
    loc_scale_module,
    make_actor_critic,
    parse_net_spec,
    recurrent_module,
    recurrent_transforms,
)


def make_base_env(
    env_cfg: Mapping, *, device: str = "cpu", seed: int = 0, **overrides
) -> HarvSpinEnv:
    """The physics env from ``cfg.env`` (a structured config of
    :class:`~harv_torchrl.envs.EnvOptions`: :func:`~harv_torchrl.envs.env_from_config`), its
    one-line errors as ``ConfigError``."""
    try:
        return env_from_config(env_cfg, device=device, seed=seed, **overrides)
    except EnvConfigError as err:
        raise ConfigError(str(err)) from None


def make_env(
    env_cfg: Mapping,
    reward_cfg: Mapping,
    *,
    gamma: float,
    device: str = "cpu",
    seed: int = 0,
    normalize: bool = True,
    **overrides,
) -> TransformedEnv:
    """Physics env + the reward's transforms (:func:`reward_stack`) + observation norm +
    episode return/length."""
    parts = [reward_stack(reward_cfg, gamma=gamma)]  # first: a bad entry fails before any work
    base = make_base_env(env_cfg, device=device, seed=seed, **overrides)
    if normalize:
        parts.append(observation_norm())
    parts += [RewardSum(), StepCounter()]
    return TransformedEnv(base, Compose(*parts))


def reward_stack(reward_cfg: Mapping, *, gamma: float) -> Compose:
    """The reward transforms of ``cfg.reward`` (``conf/reward/*.yaml``), in order: every entry
    but ``name`` is a node with a ``_target_`` (a TorchRL ``Transform`` class, e.g.
    :class:`~harv_torchrl.transforms.RewardTerm` subclasses) and its keyword arguments, built by
    ``hydra.utils.instantiate``; ``null`` entries are off. ``gamma`` goes to any transform
    whose constructor takes one that the entry does not set (potential shaping must use the
    algorithm's discount)."""
    import inspect

    from hydra.utils import get_class, instantiate
    from torchrl.envs import Transform

    parts = []
    for key, entry in plain(reward_cfg).items():
        if key == "name" or entry is None:
            continue
        require(
            isinstance(entry, Mapping) and "_target_" in entry,
            f"reward.{key} needs a _target_ (a transform class) and its arguments, e.g. "
            f"{{_target_: harv_torchrl.transforms.AltitudePenalty, weight: 0.02}}; got {entry!r}",
        )
        try:
            cls = get_class(entry["_target_"])
            kwargs = {}
            if "gamma" in inspect.signature(cls).parameters and "gamma" not in entry:
                kwargs["gamma"] = gamma
            term = instantiate(entry, **kwargs)
        except Exception as err:  # an unknown class, bad arguments (the class's own checks)
            cause = err.__cause__ or err
            raise ConfigError(f"reward.{key}: {cause}") from None
        require(
            isinstance(term, Transform),
            f"reward.{key}: {entry['_target_']} is not a TorchRL Transform",
        )
        parts.append(term)
    return Compose(*parts)


#: ``algo.behaviour_log_prob``: which log-probability PPO's ratio divides by (the trainer's
#: ``_rescore``): the collector's, recomputed by the loss's own path, or recomputed with the
#: frames the loss cannot score (saturated samples) given no policy gradient.
BEHAVIOUR_LOG_PROB = ("collected", "rescored", "drop_unscorable")


#: Type and range of the numeric ``cfg.algo`` options (``check_value``), checked first.
ALGO_LIMITS: tuple[Limit, ...] = (
    ("lr", "num", 0, 1, True),
    ("gamma", "num", 0, 1, True),
    ("gae_lambda", "num", 0, 1, False),
    ("clip_epsilon", "num", 0, None, True),
    ("epochs", "int", 1, 1_000, False),
    ("minibatch_size", "int", 1, None, False),
    ("entropy_coeff", "num", 0, None, False),
    ("critic_coeff", "num", 0, None, False),
    ("max_grad_norm", "num", 0, None, True),
    ("frames_per_batch", "int", 1, 100_000_000, False),
    ("total_frames", "int", 1, 10_000_000_000, False),
    ("critic_warmup_iters", "int", 0, None, False),
)


def validate_algo(algo: Mapping) -> dict:
    """``cfg.algo`` as a plain dict, every rule on it checked here once (types and ranges of
    :data:`ALGO_LIMITS`, the minibatch within the batch, the choices); ``ConfigError`` names
    the first bad key."""
    a = plain(algo)
    for key, kind, lo, hi, lo_open in ALGO_LIMITS:
        if a.get(key) is not None:
            check_value(f"algo.{key}", a[key], kind, lo, hi, lo_open, error=ConfigError)
    require(
        a["minibatch_size"] <= a["frames_per_batch"],
        f"algo.minibatch_size {a['minibatch_size']} exceeds frames_per_batch "
        f"{a['frames_per_batch']}",
    )
    require(
        a["lr_schedule"] in ("constant", "linear"),
        f"unknown algo.lr_schedule {a['lr_schedule']!r}; choose constant or linear",
    )
    mode = a.get("behaviour_log_prob", "collected")
    require(
        mode in BEHAVIOUR_LOG_PROB,
        f"unknown algo.behaviour_log_prob {mode!r}; choose one of {', '.join(BEHAVIOUR_LOG_PROB)}",
    )
    from .smoothness import validate_smoothness

    a["smoothness"] = validate_smoothness(a.get("smoothness"))
    require(
        a.get("critic_input", "observation") in CRITIC_INPUTS,
        f"unknown algo.critic_input {a.get('critic_input')!r}; choose one of "
        f"{', '.join(CRITIC_INPUTS)}",
    )
    return a


def make_loss(algo: Mapping, actor, critic) -> tuple[ClipPPOLoss, GAE]:
    """``ClipPPOLoss`` (advantage normalised, smooth-L1 critic) and ``GAE``."""
    a = validate_algo(algo)
    gae = GAE(gamma=a["gamma"], lmbda=a["gae_lambda"], value_network=critic, average_gae=False)
    loss = ClipPPOLoss(
        actor_network=actor,
        critic_network=critic,
        clip_epsilon=a["clip_epsilon"],
        entropy_coeff=a["entropy_coeff"],
        critic_coeff=a["critic_coeff"],
        normalize_advantage=True,
        loss_critic_type=a.get("loss_critic_type", "smooth_l1"),
    )
    return loss, gae


def make_collector(
    env, actor, algo: Mapping, *, total_frames: int | None = None, device: str = "cpu"
) -> Collector:
    """A single-process TorchRL ``Collector`` over the batched env."""
    a = plain(algo)
    n = env.batch_size.numel()
    fpb = int(a["frames_per_batch"])
    if fpb % n:
        raise ConfigError(f"algo.frames_per_batch={fpb} must be a multiple of env.num_envs={n}")
    return Collector(
        env,
        actor,
        frames_per_batch=fpb,
        total_frames=int(total_frames if total_frames is not None else a["total_frames"]),
        device=device,
        auto_register_policy_transforms=False,
    )


def make_logger(logger_cfg: Mapping, run_dir):
    """The run logger of ``cfg.logger``: ``hydra.utils.instantiate`` of its ``_target_`` (default
    :class:`~.logging.RunLogger`) with ``run_dir``; any class with ``scalars(values, step)``,
    ``image(tag, png_path, step)``, ``hparams(params, metrics)`` and ``close()`` will do."""
    from hydra.utils import instantiate

    cfg = {"_target_": "harv_torchrl.training.logging.RunLogger"} | plain(logger_cfg)
    try:
        return instantiate(cfg, run_dir=str(run_dir))
    except Exception as err:  # an unknown class or backend (the class's own check)
        raise ConfigError(f"logger: {err.__cause__ or err}") from None


def make_optimizer(loss: ClipPPOLoss, algo: Mapping) -> torch.optim.Optimizer:
    a = plain(algo)
    return torch.optim.Adam(loss.parameters(), lr=float(a["lr"]), eps=1e-5)


__all__ = [
    "ACTIVATIONS",
    "ALGO_LIMITS",
    "RECURRENT_CELLS",
    "ConfigError",
    "SoftBound",
    "Stateful",
    "make_actor_critic",
    "loc_scale_module",
    "make_base_env",
    "make_collector",
    "make_env",
    "make_logger",
    "make_loss",
    "make_optimizer",
    "parse_net_spec",
    "recurrent_module",
    "recurrent_transforms",
    "validate_algo",
]
