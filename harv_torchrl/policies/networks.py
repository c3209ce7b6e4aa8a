"""The policy and value networks, each usable on its own from Python, and the net config's
schema.

``make_actor_critic`` -> TanhNormal ``ProbabilisticActor`` (an MLP, or a GRU/LSTM cell followed by
the MLP with ``net.recurrent``) and a ``ValueOperator`` MLP; ``recurrent_transforms`` -> what a
recurrent actor needs in its env (``InitTracker`` + the hidden-state primer); ``Stateful`` -> a
recurrent policy that carries its own hidden state outside one. ``make_actor_critic`` takes
``cfg.net`` (a Hydra config node) or a plain dict, checked by :func:`validate_net` against
:data:`NET` (the training config's ``net`` group, and the net a policy file describes).
"""

from __future__ import annotations

import re
from collections.abc import Mapping

import torch
from tensordict.nn import AddStateIndependentNormalScale, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.envs import InitTracker
from torchrl.modules import (
    MLP,
    GRUModule,
    LSTMModule,
    ProbabilisticActor,
    TanhNormal,
    ValueOperator,
)

from ..checks import ConfigError, Field, Schema, check_block, plain, require
from ..transforms.surface_rate import (
    ACTIONS,
    MAX_RATE_SCALE,
    LastCommandObservation,
    SurfaceRateAction,
    with_commands,
)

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


def parse_net_spec(spec: str) -> list[int]:
    """``"256x128"`` -> ``[256, 128]``; a clear error otherwise."""
    if not isinstance(spec, str) or not NET_SPEC.match(spec):
        raise ConfigError(f"net spec {spec!r} is not of the form WIDTHxWIDTH... (e.g. 256x128)")
    widths = [int(w) for w in spec.split("x")]
    require(all(w > 0 for w in widths), f"net spec {spec!r} has a zero width")
    return widths


#: ``algo.critic_input`` values: what the critic reads (the policy's observation, or with
#: altitude and the recovered latch added).
CRITIC_INPUTS = ("observation", "privileged")
#: Widest layer and most layers of ``net.hidden`` (a 4,096 x 4,096 layer is 64 MB of float32;
#: a typo such as [40000, 40000] would ask for 6.4 GB); the widest recurrent cell too.
MAX_WIDTH, MAX_LAYERS = 4096, 8
#: ``cfg.net``: every key's type, range, choice and default.
NET: Schema = {
    "name": Field("str", null=True, default=None),
    "hidden": Field("ints", 1, MAX_WIDTH, max_len=MAX_LAYERS),
    "activation": Field("str", choices=tuple(ACTIVATIONS), default="tanh"),
    "recurrent": Field("str", choices=RECURRENT_CELLS, null=True, default=None),
    "recurrent_size": Field("int", 1, MAX_WIDTH, default=128),
    "init_log_std": Field("num", -20, 5, default=0.0),
    "scale_lb": Field("num", 0, 10, True, default=1e-4),
    "loc_bound": Field("num", 0, 1_000, True, null=True, default=None),
    # what the action means: surface positions (rad), the same with the last command observed,
    # or surface rates (rad/s, harv_torchrl.transforms.surface_rate; the last command observed)
    "action": Field("str", choices=ACTIONS, default="position"),
    # net.action=rate: the rates allowed, times the actuator's rate limits
    "rate_scale": Field("num", 0, MAX_RATE_SCALE, True, default=1.0),
}


def validate_net(net: Mapping) -> dict:
    """``cfg.net`` checked against :data:`NET` (``hidden`` may be a ``"256x128"`` spec)."""
    n = plain(net)
    if isinstance(n.get("hidden"), str):
        n["hidden"] = parse_net_spec(n["hidden"])
    return check_block("net.", n, NET, error=ConfigError)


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
    :func:`recurrent_transforms` in its env, or :class:`Stateful` outside one). Critic: MLP ->
    state value; reads ``critic_key`` (default ``obs_key``; ``"privileged"`` adds altitude and
    the recovered latch, which the policy does not see); it is never recurrent."""
    net = validate_net(net_cfg)  # types, ranges and choices of every net key (NET)
    from ..transforms.surface_rate import find_command_transform

    found = find_command_transform(env)
    kind = "position" if found is None else found.action
    require(
        kind != "rate" or found.rate_scale == net["rate_scale"],
        f"net.rate_scale={net['rate_scale']} but the env's SurfaceRateAction has "
        f"{getattr(found, 'rate_scale', None)}",
    )
    require(
        kind == net["action"],
        f"net.action={net['action']!r} but the env is built for net.action={kind!r} "
        "(training.builders.make_env(..., action=net.action) builds the matching env)",
    )
    hidden, act = net["hidden"], net["activation"]
    cell = net["recurrent"]  # null, gru or lstm (NET)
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


class ObservedCommand(nn.Module):
    """A policy that observes its last command (``net.action=position_observed``) flown in a
    position env: it reads the env's ``"observation"`` and ``"prev_action"`` (the command last
    applied), gives the policy its observation with that command appended
    (:func:`~harv_torchrl.transforms.surface_rate.with_commands`) and writes its action: the
    training env's :class:`~harv_torchrl.transforms.surface_rate.LastCommandObservation`, on
    the policy's side. ``policy`` reads the raw observation (its normaliser inside it)."""

    #: where the policy's own action is kept beside the position command (None: nowhere)
    raw_key: str | None = None

    def __init__(self, policy, transform=None) -> None:
        super().__init__()
        self.policy = policy
        # the training env's transform, for its limits and its command (never attached)
        self.transform = LastCommandObservation() if transform is None else transform

    def forward(self, td):
        if "prev_action" not in td.keys():
            raise KeyError(
                f"a policy that observes its last command (net.action={self.transform.action}) "
                'needs the env\'s "prev_action" (its last command) beside the observation, one '
                "call a control period"
            )
        obs, prev = td["observation"], td["prev_action"].to(td["observation"].dtype)
        lim = self.transform.lim(obs)
        work = td.clone(False).set("observation", with_commands(obs, prev, lim))
        action = self.policy(work)["action"].to(obs.dtype)
        if self.raw_key is not None:
            td.set(self.raw_key, action)
        return td.set("action", self.transform.command(prev, action, lim))


class RateCommand(ObservedCommand):
    """A surface-rate policy (``net.action=rate``) flown in a position env: as
    :class:`ObservedCommand`, and it writes as ``"action"`` the position command its rate moves
    to in ``control_period`` s (:func:`~harv_torchrl.transforms.surface_rate.rate_command`),
    the rate itself as ``"rate"``: the training env's
    :class:`~harv_torchrl.transforms.surface_rate.SurfaceRateAction`, on the policy's side.
    ``rate_scale`` is its ``net.rate_scale``."""

    raw_key = "rate"

    def __init__(self, policy, control_period: float, rate_scale: float = 1.0) -> None:
        super().__init__(policy, SurfaceRateAction(control_period, rate_scale))


def command_policy(policy, action: str, control_period: float | None, rate_scale: float = 1.0):
    """``policy`` (trained with ``net.action=action``) as a position controller: itself for
    ``"position"``, else wrapped in :class:`ObservedCommand` or :class:`RateCommand`
    (``control_period`` s, the one it was trained at, is needed for rates)."""
    if action == "position":
        return policy
    if action == "position_observed":
        return ObservedCommand(policy)
    if action != "rate":
        raise ValueError(f"net.action={action!r} is not one of {ACTIONS}")
    if control_period is None:
        raise ValueError("a surface-rate policy needs the control period it was trained at")
    return RateCommand(policy, float(control_period), rate_scale)


__all__ = [
    "ACTIVATIONS",
    "CRITIC_INPUTS",
    "MAX_LAYERS",
    "MAX_WIDTH",
    "NET",
    "NET_SPEC",
    "RECURRENT_CELLS",
    "ObservedCommand",
    "RateCommand",
    "SoftBound",
    "Stateful",
    "command_policy",
    "loc_scale_module",
    "make_actor_critic",
    "parse_net_spec",
    "recurrent_module",
    "recurrent_transforms",
    "validate_net",
]
