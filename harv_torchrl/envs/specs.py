"""The TorchRL specs of :class:`~.spin_env.HarvSpinEnv`: what N aircraft observe, command,
receive and end with (:func:`env_specs`), and the per-aircraft scalars its tensordict carries."""

from __future__ import annotations

import torch
from torchrl.data import Bounded, Categorical, Composite, Unbounded

from ..dynamics.params import column_names
from ..dynamics.state import OUTPUTS, observation_layout, privileged_layout
from . import terms as T
from .aircraft import PARAM_KEYS

#: Per-aircraft scalars the env carries in its tensordict.
SCALAR_KEYS: tuple[str, ...] = (
    "throttle",
    "pending_throttle",
    "time",
    "h_handover",
    "cond_time",
    "cond_start_t",
    "cond_start_h",
    "altitude_loss",
    "altitude_loss_entry",
    "time_to_recover",
    "altitude_lost",
    "time_limit",
)


def env_specs(N: int, dtype, device, throttle: bool, lo, hi) -> dict:
    """``observation_spec``, ``action_spec`` (the surface bounds ``lo``, ``hi``, and the
    throttle in [0, 1] with ``throttle``), ``reward_spec`` and ``done_spec`` of N aircraft."""

    def vec(n):
        return Unbounded(shape=(N, n), dtype=dtype, device=device)

    scalar, flag = vec(1), Categorical(2, shape=(N, 1), dtype=torch.bool, device=device)
    n_coef = len(column_names())
    params = {
        k: Unbounded(shape=(N, n_coef) if k == "coef_scale" else (N,), dtype=dtype, device=device)
        for k in PARAM_KEYS
    }
    observation = Composite(
        observation=vec(len(observation_layout(throttle))),
        privileged=vec(len(privileged_layout(throttle))),
        flight=Composite({k: scalar.clone() for k in OUTPUTS}, shape=(N,)),
        reward_terms=Composite({k: scalar.clone() for k in T.TERM_NAMES}, shape=(N,)),
        plant_state=vec(13),
        target=vec(3),
        recovered=flag.clone(),
        **{k: vec(3) for k in ("surfaces", "prev_action", "applied_action", "pending_action")},
        **{k: scalar.clone() for k in SCALAR_KEYS},
        termination_reason=Categorical(
            len(T.Termination), shape=(N, 1), dtype=torch.int64, device=device
        ),
        params=Composite(params, shape=(N,)),
        shape=(N,),
    )
    if throttle:
        lo, hi = torch.cat((lo, lo.new_zeros(1))), torch.cat((hi, hi.new_ones(1)))
    n = lo.shape[-1]
    return {
        "observation_spec": observation,
        "action_spec": Bounded(
            low=lo.expand(N, n), high=hi.expand(N, n), shape=(N, n), dtype=dtype, device=device
        ),
        "reward_spec": Unbounded(shape=(N, 1), dtype=dtype, device=device),
        "done_spec": Composite(
            done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=(N,)
        ),
    }
