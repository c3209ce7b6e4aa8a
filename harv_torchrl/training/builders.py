"""Builders of the training pipeline, each usable on its own from Python.

``make_env`` -> TransformedEnv(HarvSpinEnv, reward transforms + observation norm + episode stats);
``make_actor_critic`` -> TanhNormal ``ProbabilisticActor`` (an MLP, or a GRU/LSTM cell followed by
the MLP with ``net.recurrent``) and a ``ValueOperator`` MLP; ``recurrent_transforms`` -> what a
recurrent actor needs in its env (``InitTracker`` + the hidden-state primer);
``make_loss`` -> ``ClipPPOLoss`` and ``GAE``; ``make_collector``; ``make_optimizer``.
Each takes the matching Hydra config node (``cfg.env``, ``cfg.net``, ``cfg.algo``) or a plain dict.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

import torch
from tensordict.nn import AddStateIndependentNormalScale, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import Compose, InitTracker, RewardSum, StepCounter, TransformedEnv
from torchrl.modules import (
    MLP,
    GRUModule,
    LSTMModule,
    ProbabilisticActor,
    TanhNormal,
    ValueOperator,
)
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from ..envs import EnvConfigError, HarvSpinEnv, env_from_config
from ..transforms import observation_norm
from .errors import ConfigError, require

ACTIVATIONS: dict[str, type[nn.Module]] = {
    "tanh": nn.Tanh,
    "relu": nn.ReLU,
    "elu": nn.ELU,
    "silu": nn.SiLU,
}
NET_SPEC = re.compile(r"^\d+(x\d+)*$")


class SoftBound(nn.Module):
    """``bound * tanh(x / bound)``: the TanhNormal's pre-tanh mean kept inside +/-``bound``.

    An unbounded mean drifts far past saturation (a bang-bang teacher puts it at 20+); its
    samples then round to the action bound in float32, TanhNormal's ``log_prob`` inverts the
    rounded action to atanh(1 - eps) ~ 8.3 instead of the sampled value, and the PPO ratio of
    those frames starts at exp(-hundreds): they give no gradient at all (TorchRL's
    ``TanhNormal.rsample_and_log_prob`` documents the inversion). At ``bound`` = 4 the mean
    action still reaches 99.93 % of the travel, and samples within 3 sigma of it (sigma 0.6)
    score within 0.04 of their own log-probability.
    """

    def __init__(self, bound: float) -> None:
        super().__init__()
        self.bound = float(bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.bound * torch.tanh(x / self.bound)

    def extra_repr(self) -> str:
        return f"bound={self.bound:g}"


#: ``net.recurrent`` values: none (an MLP policy, the paper's), or a recurrent cell before it.
RECURRENT_CELLS: tuple[str, ...] = ("gru", "lstm")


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
    for key, entry in _plain(reward_cfg).items():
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


CRITIC_INPUTS = ("observation", "privileged")
#: ``algo.behaviour_log_prob``: which log-probability PPO's ratio divides by (the trainer's
#: ``_rescore``): the collector's, recomputed by the loss's own path, or recomputed with the
#: frames the loss cannot score (saturated samples) given no policy gradient.
BEHAVIOUR_LOG_PROB = ("collected", "rescored", "drop_unscorable")


def _recurrent(net: dict) -> str | None:
    cell = net.get("recurrent")
    if cell in (None, "none", False):
        return None
    require(
        cell in RECURRENT_CELLS,
        f"unknown net.recurrent {cell!r}; choose one of {', '.join(RECURRENT_CELLS)} or null",
    )
    size = net.get("recurrent_size", 128)
    require(
        isinstance(size, int) and size >= 1,
        f"net.recurrent_size must be an integer >= 1, got {size!r}",
    )
    return cell


def make_actor_critic(
    net_cfg: Mapping,
    env,
    *,
    obs_key: str = "observation",
    critic_key: str | None = None,
) -> tuple[ProbabilisticActor, ValueOperator]:
    """Actor: MLP (-> :class:`SoftBound` with ``net.loc_bound``) -> loc, state-independent
    scale (lower-bounded, as TorchRL's PPO recipes) -> TanhNormal within the action bounds;
    reads ``obs_key``. With ``net.recurrent`` (``gru`` or
    ``lstm``, ``net.recurrent_size`` units) a TorchRL ``GRUModule``/``LSTMModule`` reads
    ``obs_key`` first and the MLP reads its output (the policy then needs
    :func:`recurrent_transforms` in its env, or :func:`stateful` outside one). Critic: MLP ->
    state value; reads ``critic_key`` (default ``obs_key``; ``"privileged"`` adds altitude and
    the recovered latch, which the policy does not see); it is never recurrent."""
    net = _plain(net_cfg)
    hidden = net.get("hidden")
    if isinstance(hidden, str):
        hidden = parse_net_spec(hidden)
    require(
        bool(hidden) and all(int(w) > 0 for w in hidden),
        f"net.hidden must be a non-empty list of positive widths, got {hidden!r}",
    )
    act = net.get("activation", "tanh")
    require(
        act in ACTIVATIONS,
        f"unknown net.activation {act!r}; choose one of {', '.join(ACTIVATIONS)}",
    )
    cell = _recurrent(net)
    spec = env.action_spec_unbatched
    n_obs = env.observation_spec["observation"].shape[-1]
    n_act = spec.shape[-1]
    dev = env.device

    if critic_key is None:
        critic_key = obs_key
    else:
        require(
            critic_key in env.observation_spec.keys(),
            f"critic input {critic_key!r} is not an env output; choose one of "
            f"{', '.join(CRITIC_INPUTS)}",
        )

    def mlp(out, n_in=n_obs):
        return MLP(
            in_features=n_in,
            out_features=out,
            num_cells=list(hidden),
            activation_class=ACTIVATIONS[act],
            device=dev,
        )

    size = int(net.get("recurrent_size", 128))
    policy_net = mlp(n_act, size if cell else n_obs)
    bound = net.get("loc_bound")  # None: an unbounded mean (policies trained before it)
    require(
        bound is None or float(bound) > 0,
        f"net.loc_bound must be > 0 (or null for an unbounded mean), got {bound!r}",
    )
    low, high = spec.space.low, spec.space.high
    neutral = ((torch.zeros_like(low) - (low + high) / 2) / ((high - low) / 2)).clamp(-0.99, 0.99)
    bias = torch.atanh(neutral)
    with torch.no_grad():  # the initial mean action is neutral surfaces, not mid-range
        policy_net[-1].weight.mul_(0.01)
        policy_net[-1].bias.copy_(
            bias if bound is None else float(bound) * torch.atanh(bias / float(bound))
        )
    if bound is not None:
        policy_net = nn.Sequential(policy_net, SoftBound(float(bound)))
    body = nn.Sequential(
        policy_net,
        AddStateIndependentNormalScale(
            n_act,
            scale_lb=float(net.get("scale_lb", 1e-4)),
            init_value=float(net.get("init_log_std", 0.0)),
            device=dev,
        ),
    )
    if cell is None:
        module = TensorDictModule(body, in_keys=[obs_key], out_keys=["loc", "scale"])
    else:
        rnn = (GRUModule if cell == "gru" else LSTMModule)(
            input_size=n_obs, hidden_size=size, in_key=obs_key, out_key="embed", device=dev
        )
        module = TensorDictSequential(
            rnn, TensorDictModule(body, in_keys=["embed"], out_keys=["loc", "scale"])
        )
    actor = ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        spec=spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": spec.space.low, "high": spec.space.high},
        return_log_prob=True,
    )
    n_critic = n_obs if critic_key == obs_key else env.observation_spec[critic_key].shape[-1]
    critic = ValueOperator(mlp(1, n_critic), in_keys=[critic_key])
    return actor, critic


def recurrent_module(actor) -> GRUModule | LSTMModule | None:
    """The actor's ``GRUModule``/``LSTMModule``, or ``None`` for an MLP policy."""
    for m in actor.modules():
        if isinstance(m, (GRUModule, LSTMModule)):
            return m
    return None


def loc_scale_module(actor) -> TensorDictModule:
    """The actor's ``TensorDictModule`` writing ``loc`` and ``scale``: its ``module`` is
    ``Sequential(MLP, AddStateIndependentNormalScale)`` (after the cell of a recurrent actor)."""
    for m in actor.modules():
        if isinstance(m, TensorDictModule) and list(m.out_keys) == ["loc", "scale"]:
            return m
    raise ConfigError("the actor has no loc/scale module")  # pragma: no cover


def recurrent_transforms(actor) -> list:
    """``[InitTracker(), primer]`` for an env that a recurrent ``actor`` flies (the primer puts
    zero hidden states into every reset); ``[]`` for an MLP policy."""
    rnn = recurrent_module(actor)
    return [] if rnn is None else [InitTracker(), rnn.make_tensordict_primer()]


class Stateful(nn.Module):
    """A recurrent policy that keeps its own hidden state, for loops that do not carry it (the
    benchmark's :func:`~harv_torchrl.evaluation.simulate.simulate`, ``env.rollout`` of an env
    without :func:`recurrent_transforms`): an aircraft's state is zeroed on its first step,
    recognised by ``"time"`` (seconds since handover) being 0, and carried otherwise. An MLP
    policy passes through unchanged."""

    def __init__(self, policy) -> None:
        super().__init__()
        self.policy = policy
        rnn = recurrent_module(policy)
        # the hidden state(s) the module writes under "next" and reads back on the next step
        self.state_keys = [] if rnn is None else [k[-1] for k in rnn.out_keys[1:]]
        self._state: dict | None = None

    def forward(self, td):
        if not self.state_keys:
            return self.policy(td)
        if "time" not in td.keys():
            raise KeyError(
                'a recurrent policy outside a recurrent env needs "time" (s since '
                "handover) in its input to know where each flight starts"
            )
        first = (td["time"] <= 0).reshape(td.shape + (1,))
        work = td.select(*(k for k in td.keys() if k not in self.state_keys)).clone(False)
        work.set("is_init", first)
        if self._state is not None and self._state[self.state_keys[0]].shape[0] == td.shape[0]:
            for k in self.state_keys:
                work.set(k, self._state[k])
        out = self.policy(work)
        self._state = {k: out["next", k].detach() for k in self.state_keys}
        td.set("action", out["action"])
        return td


def validate_algo(algo: Mapping) -> dict:
    a = _plain(algo)
    require(a["lr"] > 0, f"algo.lr must be > 0, got {a['lr']}")
    require(0 < a["gamma"] <= 1, f"algo.gamma must be in (0, 1], got {a['gamma']}")
    require(0 <= a["gae_lambda"] <= 1, f"algo.gae_lambda must be in [0, 1], got {a['gae_lambda']}")
    require(a["clip_epsilon"] > 0, f"algo.clip_epsilon must be > 0, got {a['clip_epsilon']}")
    require(a["epochs"] >= 1, f"algo.epochs must be >= 1, got {a['epochs']}")
    require(
        a["frames_per_batch"] >= 1 and a["minibatch_size"] >= 1,
        "algo.frames_per_batch and algo.minibatch_size must be >= 1",
    )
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
    a = _plain(algo)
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

    cfg = {"_target_": "harv_torchrl.training.logging.RunLogger"} | _plain(logger_cfg)
    try:
        return instantiate(cfg, run_dir=str(run_dir))
    except Exception as err:  # an unknown class or backend (the class's own check)
        raise ConfigError(f"logger: {err.__cause__ or err}") from None


def make_optimizer(loss: ClipPPOLoss, algo: Mapping) -> torch.optim.Optimizer:
    a = _plain(algo)
    return torch.optim.Adam(loss.parameters(), lr=float(a["lr"]), eps=1e-5)


__all__ = [
    "ACTIVATIONS",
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
