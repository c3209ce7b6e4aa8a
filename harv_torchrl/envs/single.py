"""One aircraft of the task on floats: the fast path of the Gymnasium twin and of
:func:`~harv_torchrl.evaluation.simulate.simulate` (``harv evaluate``'s seed spin, the trainer's
seed-spin evaluation), which reads each step back as the env's tensordict
(:meth:`SingleAircraft.tensordict`).

:class:`SingleAircraft` steps the one aircraft of a :class:`~.spin_env.HarvSpinEnv` with
``num_envs=1`` between its resets. The control period runs on the compiled scalar plant
(:func:`harv_torchrl.dynamics.single.fly_period`). What ``HarvSpinEnv._step`` and
:func:`.task.observe` then do (the termination, the reward terms, the recovery latch, the
observation) is done here on Python floats, and the reward is the transforms'
:meth:`~harv_torchrl.transforms.RewardTerm.scalar_part`.

Resets, and the observation-noise draws, stay with the env and its generator, so an episode's
start is the env's own. The tests hold a flight here to the batched env to 1e-6 over a 60 s
closed-loop flight. Any env option is supported; a reward transform without ``scalar_part`` is
not (:func:`unsupported` says why, and the twin falls back to the TorchRL env).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase

from ..dynamics import SPOOL_SECONDS
from ..dynamics import single as plant
from ..dynamics.atmosphere import density
from ..dynamics.state import OBSERVED, OUTPUTS
from ..transforms.reward_term import RewardTerm
from . import terms as T
from .latch import LATCH_KEYS

_TWO_PI = 2.0 * math.pi
_GROUND = int(T.Termination.GROUND)
_REASONS = {int(r): r.name.lower() for r in T.Termination}
_N_OBS = len(OBSERVED)


def unsupported(transforms: Sequence) -> str | None:
    """Why these reward transforms cannot run on floats (``None``: they can)."""
    for t in transforms:
        if not isinstance(t, RewardTerm) or type(t).scalar_part is RewardTerm.scalar_part:
            return f"{type(t).__name__} has no scalar_part"
    return None


def _row(td: TensorDictBase, key) -> np.ndarray:
    return td.get(key).detach().reshape(-1).double().cpu().numpy().copy()


def _scalar(td: TensorDictBase, key) -> float:
    return float(td.get(key).reshape(-1)[0])


class SingleAircraft:
    """The state of one aircraft of ``env`` (``num_envs=1``) as floats, and its step.

    ``load(td)`` takes the state of a reset tensordict (after the reward transforms' reset);
    ``step(action)`` returns ``(observation float32, reward, terminated, truncated, info)`` as
    the env and ``transforms`` would."""

    def __init__(self, env, transforms: Sequence[RewardTerm]) -> None:
        why = unsupported(transforms)
        if why is not None:
            raise ValueError(f"the single-aircraft path cannot run this reward: {why}")
        if env.num_envs != 1:
            raise ValueError(f"the single-aircraft path flies num_envs=1, got {env.num_envs}")
        self.env, self.opts, self.transforms = env, env.options, list(transforms)
        self.k_nominal, self.table = plant.constants(env._params)
        as_np = lambda t: t.detach().double().cpu().numpy().copy()  # noqa: E731
        self.lo, self.hi = as_np(env._lo), as_np(env._hi)
        self.rate, self.u_max = as_np(env._rate), as_np(env._u_max)
        self.u_max_list = self.u_max.tolist()
        self.rho0 = float(density(torch.zeros((), dtype=torch.float64)))
        self.state: dict[str, Any] = {}

    # -- state ----------------------------------------------------------------------------
    def load(self, td: TensorDictBase) -> None:
        """Take the aircraft's state from a (reset) tensordict of the env."""
        s = {k: _row(td, k) for k in ("plant_state", "surfaces", "pending_action")}
        s["prev"] = _row(td, "prev_action").tolist()  # the last command, as floats
        s["target"] = _row(td, "target").tolist()
        for k in ("throttle", "pending_throttle", "time", "h_handover", "time_limit"):
            s[k] = _scalar(td, k)
        for k in LATCH_KEYS:
            s[k] = bool(td.get(k).reshape(-1)[0]) if k == "recovered" else _scalar(td, k)
        # the reward terms of this state (s of the next transition), as the transforms read them
        s["terms"] = {n: _scalar(td, ("reward_terms", n)) for n in T.TERM_NAMES}
        s["terms"]["altitude_loss"] = _scalar(td, "altitude_loss")
        p = td.get("params")
        k = self.k_nominal.copy()
        for name in ("mass", "Ixx", "Iyy", "Izz", "Ixz"):
            k[plant.CONSTANTS.index(name)] = _scalar(p, name)
        if self.env._params.principal_axes:
            k[plant.CONSTANTS.index("Ixz")] = 0.0
        o = self.opts
        # fly_period's arguments after the state and commands: this airframe and the options
        s["period_args"] = (
            _scalar(p, "thrust"),
            k,
            self.table,
            _row(p, "coef_scale"),
            o.dt,
            o.substeps,
            o.integrator == "euler",
            o.actuator == "rate_limited",
            o.throttle,
            self.rate,
            self.lo,
            self.hi,
            o.max_thrust,
            o.dt / SPOOL_SECONDS,
            self.rho0,
        )
        s["last"] = None
        self.state = s
        env = self.env
        self._template = td.select(
            *env.full_observation_spec.keys(True, True),
            *env.full_state_spec.keys(True, True),
            *env.full_done_spec.keys(True, True),
        )
        n_obs = _N_OBS + 3 + self.opts.throttle
        scalars = 4 + len(LATCH_KEYS) + len(T.TERM_NAMES) + 1
        #: tensordict()'s blocks of numbers: state, surfaces, command, pending, observation,
        #: privileged, outputs, scalars
        self._sizes = (13, 3, 3, 3, n_obs, n_obs + 2, len(OUTPUTS), scalars)

    # -- step -----------------------------------------------------------------------------
    def step(self, action: np.ndarray):
        o, s, n_act = self.opts, self.state, self.env.n_act
        a = np.asarray(action, dtype=np.float32).astype(np.float64).reshape(n_act)
        if o.validate_actions and not math.isfinite(a.sum()):
            raise ValueError(f"action must be finite; got {[a.tolist()]} at env indices [0]")
        cmd = np.maximum(np.minimum(a[:3], self.hi), self.lo)
        acting = s["pending_action"] if o.action_delay else cmd
        thr_cmd = s["throttle"]
        if o.throttle:
            thr_cmd = min(max(float(np.nan_to_num(a[3], nan=0.0)), 0.0), 1.0)
        thr_acting = s["pending_throttle"] if o.action_delay else thr_cmd
        x0 = s["plant_state"]
        x, surfaces, throttle = plant.fly_period(
            x0, s["surfaces"], s["throttle"], acting, thr_acting, *s["period_args"]
        )
        finite = math.isfinite(x.sum())
        if not finite:
            x = x0
        periods = round(s["time"] / o.control_period) + 1
        t = periods * o.control_period
        y = np.empty(13)
        plant.outputs(x, y)
        ys = y.tolist()
        V, alpha, gamma, h = ys[0], ys[1], ys[7], ys[12]
        reason = _termination(V, alpha, h, finite, o.envelope)
        failed = reason != 0
        if reason == _GROUND and o.ground != "terminate":
            failed = o.ground == "truncate_recovered" and not s["recovered"]
        terms = self._terms(ys, s["target"], surfaces.tolist(), cmd.tolist(), s["prev"], failed)
        terms["sink_rate"] = -V * math.sin(gamma)
        self._latch(terms, t, h)
        before = s["terms"]
        loss = s["h_handover"] - h
        terms.update(altitude_loss=loss, recovered=s["recovered"], terminated=failed)
        s.update(
            plant_state=x,
            surfaces=surfaces,
            prev=cmd.tolist(),
            pending_action=cmd,
            time=t,
            throttle=throttle,
            pending_throttle=thr_cmd,
            terms=terms,
        )
        truncated = (periods >= s["time_limit"] or reason != 0) and not failed
        reward = -o.failure_penalty * failed
        info = {
            "termination_reason": _REASONS[reason],
            "recovered": s["recovered"],
            "time": t,
            "altitude_loss": loss,
            "time_to_recover": s["time_to_recover"],
            "altitude_lost": s["altitude_lost"],
            "applied_action": cmd,
        }
        for term in self.transforms:
            part = term.scalar_part(before, terms)
            info["reward/" + term.part_name] = part
            reward = reward + part
        obs = np.empty(_N_OBS + 3 + o.throttle, dtype=np.float32)
        obs[:_N_OBS] = y[:_N_OBS]
        obs[_N_OBS : _N_OBS + 3] = s["target"]
        if o.throttle:
            obs[-1] = throttle
        s["last"] = (y, obs.astype(np.float64), reason, failed, truncated)
        if o.obs_noise > 0:
            eps = torch.randn(1, _N_OBS, generator=self.env.rng, dtype=self.env.dtype)
            std = self.env._obs_std.double().numpy()
            obs[:_N_OBS] = y[:_N_OBS] + o.obs_noise * std * eps.double().numpy()[0]
        s["observation"] = obs
        return obs, float(reward), failed, truncated, info

    def tensordict(self) -> TensorDictBase:
        """The env's ``step(...)["next"]`` of the last :meth:`step` as a new tensordict in the
        env's dtype (every entry of the base env's, its reward without the transforms): what
        a controller reads and :func:`~harv_torchrl.evaluation.simulate.simulate` records.
        The numbers go to torch in one conversion (split into views), the entries a step does
        not change (target, airframe, limits) are the reset's tensors, as in the env."""
        s = self.state
        if s.get("last") is None:
            raise RuntimeError("tensordict() needs a step() after load()")
        y, clean, reason, failed, truncated = s["last"]
        terms, cmd = s["terms"], s["prev"]
        scalars = [s["time"], s["throttle"], s["pending_throttle"], terms["altitude_loss"]]
        scalars += [float(s[k]) for k in LATCH_KEYS]
        scalars += [terms[k] for k in T.TERM_NAMES]
        scalars.append(-self.opts.failure_penalty * failed)
        flat = np.concatenate(
            (
                s["plant_state"],
                s["surfaces"],
                cmd,
                s["pending_action"],
                s["observation"],
                clean,
                (y[12], float(s["recovered"])),
                y,
                scalars,
            )
        )
        parts = torch.from_numpy(flat).to(self.env.dtype).view(1, -1).split(self._sizes, -1)
        x, surfaces, applied, pending, obs, privileged, flight, scalars = parts
        one = scalars.split(1, -1)
        n_latch, n_terms = len(LATCH_KEYS), len(T.TERM_NAMES)
        latch = dict(zip(LATCH_KEYS, one[4 : 4 + n_latch]))
        latch["recovered"] = torch.tensor([[s["recovered"]]])
        flag = lambda v: torch.tensor([[bool(v)]])  # noqa: E731
        t = self._template
        return TensorDict(
            {
                **{k: t.get(k) for k in ("target", "h_handover", "time_limit", "params")},
                "plant_state": x,
                "surfaces": surfaces,
                "prev_action": applied,
                "pending_action": pending,
                "applied_action": applied,
                "time": one[0],
                "throttle": one[1],
                "pending_throttle": one[2],
                "altitude_loss": one[3],
                **latch,
                "observation": obs,
                "privileged": privileged,
                "flight": dict(zip(OUTPUTS, flight.split(1, -1))),
                "reward_terms": dict(zip(T.TERM_NAMES, one[4 + n_latch : 4 + n_latch + n_terms])),
                "reward": one[-1],
                "termination_reason": torch.tensor([[reason]]),
                "done": flag(failed or truncated),
                "terminated": flag(failed),
                "truncated": flag(truncated),
            },
            batch_size=t.batch_size,
            device=t.device,
        )

    def _terms(self, y, target, surfaces, cmd, prev, failed) -> dict[str, float]:
        """:func:`.terms.reward_terms` on floats (``sink_rate`` is added by the caller)."""
        p, q, r = y[3], y[4], y[5]
        rate_sq = p * p + q * q + r * r
        e_a = y[1] - target[0]
        um = self.u_max_list
        return {
            "rate_sq": rate_sq,
            "rate_norm": math.sqrt(rate_sq),
            "rate_max": max(abs(p), abs(q), abs(r)),
            "coupling": abs(p * q) + abs(q * r) + abs(p * r),
            "alpha_err": e_a,
            "beta_err": y[2] - target[1],
            "mu_err": (y[6] - target[2] + math.pi) % _TWO_PI - math.pi,
            "alpha_err_q": e_a * q,
            "action_energy": sum((v / m) ** 2 for v, m in zip(surfaces, um)),
            "action_rate": sum(((c - b) / m) ** 2 for c, b, m in zip(cmd, prev, um)),
            "failure": float(failed),
        }

    def _latch(self, terms: dict[str, float], t: float, h: float) -> None:
        """:func:`.latch.update_latch` on floats."""
        s, crit, period = self.state, self.opts.recovery, self.opts.control_period
        cond = (
            terms["rate_norm"] < crit.rate
            and abs(terms["alpha_err"]) < crit.alpha
            and abs(terms["beta_err"]) < crit.beta
            and abs(terms["mu_err"]) < crit.mu
        )
        before = s["cond_time"]
        held = round(before / period) + 1 if before >= 0 else 0
        if cond and before < 0:
            s["cond_start_t"], s["cond_start_h"] = t, h
        newly = cond and held >= self.opts.periods(crit.hold_s) and not s["recovered"]
        s["cond_time"] = held * period if cond else -1.0
        if newly:
            s["recovered"] = True
            s["time_to_recover"] = s["cond_start_t"]
            s["altitude_lost"] = s["h_handover"] - s["cond_start_h"]


def _termination(V: float, alpha: float, h: float, finite: bool, env: T.Envelope) -> int:
    """:func:`.terms.termination` on floats: the first matching reason."""
    if not finite:
        return int(T.Termination.NUMERICAL)
    if alpha < env.alpha_min or alpha > env.alpha_max:
        return int(T.Termination.ALPHA_ENVELOPE)
    if V < env.v_min or V > env.v_max:
        return int(T.Termination.AIRSPEED)
    if h < env.h_min:
        return int(T.Termination.GROUND)
    return int(T.Termination.NONE)
