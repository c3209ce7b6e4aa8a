"""A teacher's warm start for PPO: DAgger (Ross, Gordon & Bagnell, AISTATS 2011) from a
model-based controller on the training env, before the first PPO batch.

Why: PPO from scratch has to discover, from the reward alone, that an upset is recovered by
arresting the rotation first and then pulling to alpha_d; on the mixed training distribution
that took millions of frames of crashes. A sliding-mode controller on the same plant already knows
how (docs/evaluation.md: it recovers the held-out departures), so the policy starts as its imitation
and PPO then improves on it against the reward (which, unlike the SMC, prices altitude).

The loop (``algo.teacher``): for ``iterations`` rounds, the training env is flown for ``steps``
control periods (all ``num_envs`` aircraft, auto-reset) by a mixture: each aircraft, each step,
applies the teacher's action with probability beta (1 in the first round, linearly down to
``beta_end``) and the student's deterministic action otherwise; every visited state is labelled
with the teacher's action. The student (the PPO actor's mean) is then fit on everything
gathered so far (mean squared error in surface travel units, Adam, ``epochs`` passes), so it
learns what to do in the states *its own* mistakes lead to, not only on the teacher's
trajectories. The observation normaliser's statistics are gathered on these flights too.

Afterwards the actor's exploration scale is set to ``init_std`` (pre-tanh), so PPO starts near
the imitation instead of from the initial unit-variance policy, and the trainer updates only the
critic for ``algo.critic_warmup_iters`` PPO iterations (its values are those of the imitation).
"""

from __future__ import annotations

import math
import time

import torch
from tensordict.nn import AddStateIndependentNormalScale
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ..checks import ConfigError
from ..controllers import make_controller
from ..dynamics.state import OBSERVED
from ..transforms.surface_rate import find_command_transform


def _policy_net(actor):
    """The MLP producing the TanhNormal ``loc`` inside the ``ProbabilisticActor`` (after the
    recurrent cell of a recurrent actor) and its scale module."""
    from ..policies.networks import loc_scale_module

    body = loc_scale_module(actor).module
    return body[0], body[1]


def _squash(actor, loc: torch.Tensor) -> torch.Tensor:
    spec = actor.spec["action"] if "action" in actor.spec.keys() else actor.spec
    low, high = spec.space.low, spec.space.high
    return low + (high - low) * (torch.tanh(loc) + 1) / 2


def mean_action(actor, obs_norm: torch.Tensor) -> torch.Tensor:
    """The actor's deterministic action for normalised observations (differentiable)."""
    net, _ = _policy_net(actor)
    return _squash(actor, net(obs_norm))


def _sequence_mean_action(actor, rnn, seq) -> torch.Tensor:
    """A recurrent actor's deterministic actions over ``seq`` ``(B, T)`` (normalised
    ``"observation"``, ``"is_init"`` and the hidden state at each row's start), in TorchRL's
    recurrent mode (differentiable, BPTT over T)."""
    from torchrl.modules import set_recurrent_mode

    net, _ = _policy_net(actor)
    with set_recurrent_mode(True):
        out = rnn(seq)
    return _squash(actor, net(out["embed"]))


def raw_observation(td, *, throttle: bool = False) -> torch.Tensor:
    """The policy's observation before its normaliser, rebuilt from an env tensordict: the
    eight observed flight outputs, the target (and the throttle of a throttled env)."""
    parts = [td["flight", k] for k in OBSERVED] + [td["target"]]
    return torch.cat(parts + ([td["throttle"]] if throttle else []), -1)


def teacher_label(teacher, td, *, throttle: bool = False, command=None):
    """``(raw, label)`` at an env state ``td``: the student's observation before its
    normaliser (:func:`raw_observation`) and the teacher's action on it. With ``command`` (the
    env's :func:`~harv_torchrl.transforms.surface_rate.find_command_transform`) the observation
    gains the last command, and for a
    :class:`~harv_torchrl.transforms.surface_rate.SurfaceRateAction` the label is the rate from
    it to the teacher's position (:func:`~harv_torchrl.transforms.surface_rate.rate_label`);
    the teacher reads the eleven."""
    raw = raw_observation(td, throttle=throttle)
    a_t = teacher(td.clone(False).set("observation", raw))["action"]
    if command is None:
        return raw, a_t
    return command.student(raw, td["prev_action"].to(raw.dtype), a_t.to(raw.dtype))


def normalize_obs(obs_norm_module, obs: torch.Tensor) -> torch.Tensor:
    """Raw observations normalised by the env's normaliser (as they are once it has stats)."""
    if obs_norm_module is None or not obs_norm_module.initialized:
        return obs
    return (obs - obs_norm_module.loc["observation"]) / obs_norm_module.scale["observation"]


def dagger(
    env,
    actor,
    obs_norm_module,
    cfg: dict,
    *,
    log=None,
    seed: int = 0,
    should_stop=None,
    smoothness=None,
    demos=None,
) -> dict:
    """Run the warm start on ``env`` (the training ``TransformedEnv``); returns statistics
    (``frames``, ``seconds``, the final imitation loss, the teacher's share of actions).
    ``should_stop()`` is polled every step (Ctrl-C): the warm start then ends after fitting
    what it has gathered. ``smoothness`` (:class:`~.smoothness.Smoothness`, ``algo.smoothness``)
    with ``warm_start`` adds its spatial term to the imitation loss of an MLP actor (the buffer
    keeps no transitions for the temporal one).

    A recurrent actor (``net.recurrent``) flies with its hidden state carried by the env's
    :func:`~harv_torchrl.policies.networks.recurrent_transforms`, and is fit on each round's
    rows (``steps`` consecutive control periods of one aircraft, from the hidden state it had at
    the round's start) by back-propagation through time instead of on shuffled frames.
    ``demos`` (:class:`~.demo_loss.DemoLoss`, ``algo.demos``) with ``warm_start`` adds its
    demonstration term, at its initial weight, to every minibatch of an MLP actor's fit."""
    from tensordict import TensorDict

    from ..policies.networks import recurrent_module

    teacher = make_controller(cfg["name"], **(cfg.get("options") or {}))
    throttled = bool(getattr(getattr(env, "base_env", env), "throttle", False))
    if throttled:
        from ..controllers.throttle import ThrottleProcedure

        teacher = ThrottleProcedure(teacher)  # idle, then military power once recovered
    # An actor that reads its last command too (net.action=position_observed or rate); for a
    # surface-rate one the teacher's positions become the rates that reach them (rate_label)
    # before they are labels or flown.
    command = find_command_transform(env)
    spec = actor.spec["action"] if "action" in actor.spec.keys() else actor.spec
    low, high = spec.space.low, spec.space.high
    half = (high - low) / 2
    net, scale_module = _policy_net(actor)
    rnn = recurrent_module(actor)
    state_keys = [] if rnn is None else [k[-1] for k in rnn.out_keys[1:]]
    params = list(net.parameters()) + ([] if rnn is None else list(rnn.parameters()))
    opt = torch.optim.Adam(params, lr=float(cfg["lr"]))
    gen = torch.Generator(device=env.device).manual_seed(seed + 12345)
    use = smoothness is not None and smoothness.warm_start and smoothness.spatial > 0
    spatial = smoothness if use else None
    demo = demos if demos is not None and demos.warm_start else None
    n_iter, steps = int(cfg["iterations"]), int(cfg["steps"])
    beta_end = float(cfg["beta_end"])
    obs_buf: list[torch.Tensor] = []
    act_buf: list[torch.Tensor] = []
    rounds: list[TensorDict] = []  # recurrent: one (N, steps) TensorDict per round
    frames, t0 = 0, time.perf_counter()
    stats: dict = {}
    td = env.reset()
    stopped = False
    for it in range(n_iter):
        beta = 1.0 - (1.0 - beta_end) * it / max(n_iter - 1, 1)
        teacher_steps = 0.0
        start = {k: td[k].clone() for k in state_keys}
        seq_obs, seq_init, seq_act = [], [], []
        with torch.no_grad():
            for _ in range(steps):
                # The env's normaliser rewrites "observation" in place: the teacher reads the
                # raw one, rebuilt from the flight outputs and the target.
                raw, a_t = teacher_label(teacher, td, throttle=throttled, command=command)
                with set_exploration_type(ExplorationType.DETERMINISTIC):
                    if rnn is None:
                        a_s = mean_action(actor, td["observation"])
                    else:  # writes ("next", hidden) into td, which the env step carries on
                        seq_init.append(td["is_init"].clone())
                        a_s = actor(td)["action"]
                use_t = torch.rand(a_t.shape[0], 1, generator=gen, device=a_t.device) < beta
                teacher_steps += float(use_t.float().mean()) / steps
                if rnn is None:
                    obs_buf.append(raw)
                    act_buf.append(a_t.clone())
                else:
                    seq_obs.append(raw)
                    seq_act.append(a_t.clone())
                td.set("action", torch.where(use_t, a_t, a_s))
                _, td = env.step_and_maybe_reset(td)
                frames += a_t.shape[0]
                if should_stop is not None and should_stop():
                    stopped = True
                    break
        if rnn is None:
            obs = torch.cat(obs_buf)
            act = torch.cat(act_buf)
            if obs.shape[0] > int(cfg["max_samples"]):  # keep the most recent
                keep = int(cfg["max_samples"])
                obs, act = obs[-keep:], act[-keep:]
                obs_buf, act_buf = [obs], [act]
            x = normalize_obs(obs_norm_module, obs)
            n_samples = x.shape[0]
        else:
            T = len(seq_obs)
            rounds.append(
                TensorDict(
                    {
                        "raw": torch.stack(seq_obs, 1),
                        "is_init": torch.stack(seq_init, 1),
                        "teacher": torch.stack(seq_act, 1),
                    }
                    | {
                        k: torch.cat(
                            (
                                v.unsqueeze(1),
                                torch.zeros_like(v).unsqueeze(1).expand(-1, T - 1, *v.shape[1:]),
                            ),
                            1,
                        )
                        for k, v in start.items()
                    },
                    batch_size=(td.shape[0], T),
                )
            )
            while len(rounds) > 1 and sum(r.numel() for r in rounds[1:]) >= int(cfg["max_samples"]):
                rounds.pop(0)
            n_samples = sum(r.numel() for r in rounds)
        total, count, demo_total = 0.0, 0, 0.0
        for _ in range(int(cfg["epochs"])):
            if rnn is None:
                for idx in torch.randperm(x.shape[0], device=x.device).split(
                    int(cfg["minibatch_size"])
                ):
                    pred = mean_action(actor, x[idx])
                    loss = (((pred - act[idx]) / half) ** 2).mean()
                    if spatial is not None:
                        loss = loss + spatial.loss(x[idx], generator=gen)[0]
                    total, count = total + float(loss.detach()), count + 1
                    if demo is not None:  # logged apart: the imitation loss stays comparable
                        reg, part = demo.loss(obs_norm_module, demo.weight_at(0))
                        loss = loss + reg
                        demo_total += part["demo"]
                    opt.zero_grad(set_to_none=True)
                    loss.backward()
                    torch.nn.utils.clip_grad_norm_(params, 1.0)
                    opt.step()
                continue
            for r in rounds:
                per = max(1, int(cfg["minibatch_size"]) // r.shape[1])
                for idx in torch.randperm(r.shape[0], device=r.device).split(per):
                    seq = r[idx]
                    seq.set(rnn.in_keys[0], normalize_obs(obs_norm_module, seq["raw"]))
                    pred = _sequence_mean_action(actor, rnn, seq)
                    loss = (((pred - seq["teacher"]) / half) ** 2).mean()
                    opt.zero_grad(set_to_none=True)
                    loss.backward()
                    torch.nn.utils.clip_grad_norm_(params, 1.0)
                    opt.step()
                    total, count = total + float(loss.detach()), count + 1
        stats = {
            "teacher/imitation_loss": total / max(count, 1),
            **({"teacher/demo_loss": demo_total / max(count, 1)} if demo is not None else {}),
            "teacher/beta": beta,
            "teacher/teacher_share": teacher_steps,
            "teacher/frames": frames,
            "teacher/samples": n_samples,
            "teacher/iteration": it + 1,
            "teacher/elapsed_s": time.perf_counter() - t0,
        }
        if not math.isfinite(stats["teacher/imitation_loss"]):
            raise FloatingPointError("imitation loss became non-finite; lower algo.teacher.lr")
        if log is not None:
            log(stats, frames)
        if stopped:
            break
    with torch.no_grad():
        if not isinstance(scale_module, AddStateIndependentNormalScale):  # pragma: no cover
            raise ConfigError("the actor has no state-independent scale to set")
        for p in scale_module.parameters():
            p.fill_(math.log(float(cfg["init_std"])))
    return stats
