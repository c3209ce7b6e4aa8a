"""Builders of the training pipeline, each usable on its own from Python.

``make_env`` -> TransformedEnv(HarvSpinEnv, reward transforms + observation norm + episode stats);
``make_loss`` -> ``ClipPPOLoss`` and ``GAE``; ``make_collector``; ``make_optimizer``;
``make_logger``. Each takes the matching Hydra config node (``cfg.env``, ``cfg.algo``,
``cfg.logger``) or a plain dict. The networks (``make_actor_critic``, ``recurrent_transforms``,
``Stateful``, ...) live in :mod:`harv_torchrl.policies.networks`, the config's rules in
:mod:`.schema`.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torchrl.collectors import Collector
from torchrl.envs import Compose, RewardSum, StepCounter, TransformedEnv
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from ..checks import ConfigError, plain, require
from ..envs import EnvConfigError, HarvSpinEnv, env_from_config
from ..transforms import observation_norm
from .schema import RUN_LOGGER, check_frames_per_batch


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
    action: str = "position",
    rate_scale: float = 1.0,
    **overrides,
) -> TransformedEnv:
    """Physics env + the reward's transforms (:func:`reward_stack`) + observation norm +
    episode return/length; ``action`` (``net.action``) other than ``"position"`` puts its
    :func:`~harv_torchrl.transforms.surface_rate.command_transform` (``rate_scale``,
    ``net.rate_scale``) before the norm."""
    from ..transforms.surface_rate import ACTIONS, command_transform

    require(action in ACTIONS, f"net.action={action!r} is not one of {ACTIONS}")
    parts = [reward_stack(reward_cfg, gamma=gamma)]  # first: a bad entry fails before any work
    base = make_base_env(env_cfg, device=device, seed=seed, **overrides)
    command = command_transform(action, base.control_period, rate_scale)
    if command is not None:  # (it refuses a throttle env itself)
        parts.append(command)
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


def make_loss(algo: Mapping, actor, critic) -> tuple[ClipPPOLoss, GAE]:
    """``ClipPPOLoss`` (advantage normalised, smooth-L1 critic) and ``GAE`` from a checked
    ``cfg.algo`` (:func:`~.schema.validate_algo`, which completes its defaults)."""
    a = plain(algo)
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
    check_frames_per_batch(fpb, n)
    total = int(total_frames if total_frames is not None else a["total_frames"])
    # whole batches: the collector rounds up anyway (and warns that it does)
    total = -(-total // fpb) * fpb
    return Collector(
        env,
        actor,
        frames_per_batch=fpb,
        total_frames=total,
        device=device,
        auto_register_policy_transforms=False,
    )


def make_logger(logger_cfg: Mapping, run_dir):
    """The run logger of ``cfg.logger``: ``hydra.utils.instantiate`` of its ``_target_`` (default
    :class:`~.logging.RunLogger`) with ``run_dir``; any class with ``scalars(values, step)``,
    ``image(tag, png_path, step)``, ``hparams(params, metrics)`` and ``close()`` will do."""
    from hydra.utils import instantiate

    cfg = {"_target_": RUN_LOGGER} | plain(logger_cfg)
    try:
        return instantiate(cfg, run_dir=str(run_dir))
    except Exception as err:  # an unknown class or backend (the class's own check)
        raise ConfigError(f"logger: {err.__cause__ or err}") from None


def make_optimizer(loss: ClipPPOLoss, algo: Mapping) -> torch.optim.Optimizer:
    a = plain(algo)
    return torch.optim.Adam(loss.parameters(), lr=float(a["lr"]), eps=1e-5)


__all__ = [
    "make_base_env",
    "make_collector",
    "make_env",
    "make_logger",
    "make_loss",
    "make_optimizer",
    "reward_stack",
]
