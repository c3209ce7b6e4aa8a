"""Builders of the training pipeline, each usable on its own from Python.

``make_env`` -> TransformedEnv(HarvSpinEnv, reward transforms + observation norm + episode stats);
``make_actor_critic`` -> TanhNormal ``ProbabilisticActor`` and ``ValueOperator`` MLPs;
``make_loss`` -> ``ClipPPOLoss`` and ``GAE``; ``make_collector``; ``make_optimizer``.
Each takes the matching Hydra config node (``cfg.env``, ``cfg.net``, ``cfg.algo``) or a plain dict.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

import torch
from tensordict.nn import AddStateIndependentNormalScale, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import Compose, RewardSum, StepCounter, TransformedEnv
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from ..envs import HarvSpinEnv
from ..transforms import REWARDS, observation_norm, reward_transforms
from .errors import ConfigError, require

ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU,
                                           "silu": nn.SiLU}
NET_SPEC = re.compile(r"^\d+(x\d+)*$")


def _plain(node: Any) -> dict:
    if node is None:
        return {}
    try:
        from omegaconf import OmegaConf

        if OmegaConf.is_config(node):
            return OmegaConf.to_container(node, resolve=True)
    except ImportError:  # pragma: no cover
        pass
    return dict(node)


def parse_net_spec(spec: str) -> list[int]:
    """``"256x128"`` -> ``[256, 128]``; a clear error otherwise."""
    if not isinstance(spec, str) or not NET_SPEC.match(spec):
        raise ConfigError(f"net spec {spec!r} is not of the form WIDTHxWIDTH... (e.g. 256x128)")
    widths = [int(w) for w in spec.split("x")]
    require(all(w > 0 for w in widths), f"net spec {spec!r} has a zero width")
    return widths


def make_base_env(env_cfg: Mapping, *, device: str = "cpu", seed: int = 0,
                  **overrides) -> HarvSpinEnv:
    """The physics env from ``cfg.env`` (keys are ``HarvSpinEnv`` keyword arguments)."""
    kwargs = {k: v for k, v in _plain(env_cfg).items() if k != "name"} | overrides
    if kwargs.get("target_alpha_range") is not None:
        kwargs["target_alpha_range"] = tuple(kwargs["target_alpha_range"])
    try:
        return HarvSpinEnv(device=device, seed=seed, **kwargs)
    except (TypeError, ValueError) as err:  # unknown keys; the env's own range checks
        raise ConfigError(f"env config: {err}") from None


def make_env(env_cfg: Mapping, reward_cfg: Mapping, *, gamma: float, device: str = "cpu",
             seed: int = 0, normalize: bool = True, **overrides) -> TransformedEnv:
    """Physics env + named reward transforms + observation norm + episode return/length."""
    reward = _plain(reward_cfg)
    name = reward.pop("name", "pbrs")
    require(name in REWARDS, f"unknown reward {name!r}; choose one of {', '.join(REWARDS)}")
    base = make_base_env(env_cfg, device=device, seed=seed, **overrides)
    parts = [reward_transforms(name, gamma=gamma, **reward)]
    if normalize:
        parts.append(observation_norm())
    parts += [RewardSum(), StepCounter()]
    return TransformedEnv(base, Compose(*parts))


CRITIC_INPUTS = ("observation", "privileged")


def make_actor_critic(net_cfg: Mapping, env, *, obs_key: str = "observation",
                      critic_key: str | None = None,
                      ) -> tuple[ProbabilisticActor, ValueOperator]:
    """Actor: MLP -> loc, state-independent scale (lower-bounded, as TorchRL's PPO recipes) ->
    TanhNormal within the action bounds; reads ``obs_key``. Critic: MLP -> state value; reads
    ``critic_key`` (default ``obs_key``; ``"privileged"`` adds altitude and the recovered latch,
    which the policy does not see)."""
    net = _plain(net_cfg)
    hidden = net.get("hidden")
    if isinstance(hidden, str):
        hidden = parse_net_spec(hidden)
    require(bool(hidden) and all(int(w) > 0 for w in hidden),
            f"net.hidden must be a non-empty list of positive widths, got {hidden!r}")
    act = net.get("activation", "tanh")
    require(act in ACTIVATIONS, f"unknown net.activation {act!r}; choose one of "
                                f"{', '.join(ACTIVATIONS)}")
    spec = env.action_spec_unbatched
    n_obs = env.observation_spec["observation"].shape[-1]
    n_act = spec.shape[-1]
    dev = env.device

    if critic_key is None:
        critic_key = obs_key
    else:
        require(critic_key in env.observation_spec.keys(),
                f"critic input {critic_key!r} is not an env output; choose one of "
                f"{', '.join(CRITIC_INPUTS)}")

    def mlp(out, n_in=n_obs):
        return MLP(in_features=n_in, out_features=out, num_cells=list(hidden),
                   activation_class=ACTIVATIONS[act], device=dev)

    policy_net = mlp(n_act)
    low, high = spec.space.low, spec.space.high
    neutral = ((torch.zeros_like(low) - (low + high) / 2) / ((high - low) / 2)).clamp(-0.99, 0.99)
    with torch.no_grad():  # the initial mean action is neutral surfaces, not mid-range
        policy_net[-1].weight.mul_(0.01)
        policy_net[-1].bias.copy_(torch.atanh(neutral))
    body = nn.Sequential(policy_net, AddStateIndependentNormalScale(
        n_act, scale_lb=float(net.get("scale_lb", 1e-4)),
        init_value=float(net.get("init_log_std", 0.0)), device=dev))
    actor = ProbabilisticActor(
        TensorDictModule(body, in_keys=[obs_key], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"], spec=spec, distribution_class=TanhNormal,
        distribution_kwargs={"low": spec.space.low, "high": spec.space.high},
        return_log_prob=True)
    n_critic = n_obs if critic_key == obs_key else env.observation_spec[critic_key].shape[-1]
    critic = ValueOperator(mlp(1, n_critic), in_keys=[critic_key])
    return actor, critic


def validate_algo(algo: Mapping) -> dict:
    a = _plain(algo)
    require(a["lr"] > 0, f"algo.lr must be > 0, got {a['lr']}")
    require(0 < a["gamma"] <= 1, f"algo.gamma must be in (0, 1], got {a['gamma']}")
    require(0 <= a["gae_lambda"] <= 1, f"algo.gae_lambda must be in [0, 1], got "
                                       f"{a['gae_lambda']}")
    require(a["clip_epsilon"] > 0, f"algo.clip_epsilon must be > 0, got {a['clip_epsilon']}")
    require(a["epochs"] >= 1, f"algo.epochs must be >= 1, got {a['epochs']}")
    require(a["frames_per_batch"] >= 1 and a["minibatch_size"] >= 1,
            "algo.frames_per_batch and algo.minibatch_size must be >= 1")
    require(a["minibatch_size"] <= a["frames_per_batch"],
            f"algo.minibatch_size {a['minibatch_size']} exceeds frames_per_batch "
            f"{a['frames_per_batch']}")
    require(a["lr_schedule"] in ("constant", "linear"),
            f"unknown algo.lr_schedule {a['lr_schedule']!r}; choose constant or linear")
    require(a.get("critic_input", "observation") in CRITIC_INPUTS,
            f"unknown algo.critic_input {a.get('critic_input')!r}; choose one of "
            f"{', '.join(CRITIC_INPUTS)}")
    return a


def make_loss(algo: Mapping, actor, critic) -> tuple[ClipPPOLoss, GAE]:
    """``ClipPPOLoss`` (advantage normalised, smooth-L1 critic) and ``GAE``."""
    a = validate_algo(algo)
    gae = GAE(gamma=a["gamma"], lmbda=a["gae_lambda"], value_network=critic, average_gae=False)
    loss = ClipPPOLoss(actor_network=actor, critic_network=critic,
                       clip_epsilon=a["clip_epsilon"], entropy_coeff=a["entropy_coeff"],
                       critic_coeff=a["critic_coeff"], normalize_advantage=True,
                       loss_critic_type=a.get("loss_critic_type", "smooth_l1"))
    return loss, gae


def make_collector(env, actor, algo: Mapping, *, total_frames: int | None = None,
                   device: str = "cpu") -> Collector:
    """A single-process TorchRL ``Collector`` over the batched env."""
    a = _plain(algo)
    n = env.batch_size.numel()
    fpb = int(a["frames_per_batch"])
    if fpb % n:
        raise ConfigError(f"algo.frames_per_batch={fpb} must be a multiple of env.num_envs={n}")
    return Collector(env, actor, frames_per_batch=fpb,
                     total_frames=int(total_frames if total_frames is not None
                                      else a["total_frames"]), device=device,
                     auto_register_policy_transforms=False)


def make_optimizer(loss: ClipPPOLoss, algo: Mapping) -> torch.optim.Optimizer:
    a = _plain(algo)
    return torch.optim.Adam(loss.parameters(), lr=float(a["lr"]), eps=1e-5)


__all__ = [
    "ACTIVATIONS", "ConfigError", "make_actor_critic", "make_base_env", "make_collector",
    "make_env", "make_loss", "make_optimizer", "parse_net_spec", "validate_algo",
]
