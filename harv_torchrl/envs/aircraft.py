"""Per-aircraft airframes: the one place that samples them and turns them into plant
parameters (the env, the model-based controllers and the benchmark's load factor use it).

An env tensordict carries each aircraft's airframe under ``"params"`` (:data:`PARAM_KEYS`):
mass, inertia, idle thrust and a factor on each of the 33 aerodynamic derivative columns. With a
spread ``{"coef": c, "mass": m, "inertia": i}`` they are the nominal values times independent
uniform factors in [1 - width, 1 + width] (one inertia factor for all four moments, so the
inertia tensor stays physical).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import torch
from tensordict import TensorDict, TensorDictBase

from ..dynamics import HarvParams
from ..dynamics.params import column_names

PARAM_KEYS: tuple[str, ...] = ("mass", "Ixx", "Iyy", "Izz", "Ixz", "thrust", "coef_scale")


def sample_airframes(
    n: int,
    base: HarvParams,
    spread: Mapping[str, float],
    thrust: float,
    rng: torch.Generator,
    *,
    dtype: torch.dtype,
    device,
) -> TensorDict:
    """``"params"`` of ``n`` aircraft drawn around ``base`` (:data:`PARAM_KEYS`, batch
    ``(n,)``); a zero width gives the nominal value (and still draws, so the generator's
    stream does not depend on the spread)."""

    def factor(width: float, shape=(n,)) -> torch.Tensor:
        u = torch.rand(shape, generator=rng, device=device, dtype=dtype)
        return 1.0 + width * (2.0 * u - 1.0)

    inertia = factor(spread.get("inertia", 0.0))
    return TensorDict(
        {
            "mass": base.mass * factor(spread.get("mass", 0.0)),
            "Ixx": base.Ixx * inertia,
            "Iyy": base.Iyy * inertia,
            "Izz": base.Izz * inertia,
            "Ixz": base.Ixz * inertia,
            "thrust": torch.full((n,), thrust, dtype=dtype, device=device),
            "coef_scale": factor(spread.get("coef", 0.0), (n, len(column_names()))),
        },
        batch_size=(n,),
        device=device,
    )


def airframe(base: HarvParams, params: TensorDictBase | None) -> HarvParams:
    """``base`` with each aircraft's mass, inertia and derivative factors from ``params``
    (``None``: ``base`` itself)."""
    if params is None:
        return base
    return dataclasses.replace(
        base,
        mass=params["mass"],
        Ixx=params["Ixx"],
        Iyy=params["Iyy"],
        Izz=params["Izz"],
        Ixz=params["Ixz"],
        coef_scale=params["coef_scale"],
    )
