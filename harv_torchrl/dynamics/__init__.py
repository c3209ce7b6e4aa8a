"""The batched, differentiable F/A-18 HARV plant: pure functions on tensors shaped ``(..., n)``.

One concept a module: :mod:`.state` (layouts and units), :mod:`.params` (airframe and table),
:mod:`.atmosphere`, :mod:`.aero`, :mod:`.rigid_body`, :mod:`.quaternion`, :mod:`.frames`,
:mod:`.equations` (body-axis EOM), :mod:`.wind_axis` (the paper's form), :mod:`.integrators`,
:mod:`.actuators`.
"""

from __future__ import annotations

from .actuators import rate_bounds, rate_limited, saturate, surface_bounds
from .atmosphere import ALTITUDE_RANGE_FT, atmosphere, density
from .equations import state_derivative
from .frames import air_data, body_to_wind, flight_outputs, wind_to_body
from .integrators import euler, integrate, plant_step, rk4
from .params import (
    DEG,
    IDLE_THRUST_LBF,
    MILITARY_THRUST_LBF,
    RAD2DEG,
    SPOOL_SECONDS,
    THRUST_LAPSE,
    HarvParams,
    default_params,
)
from .wind_axis import wind_axis_derivatives

__all__ = [
    "ALTITUDE_RANGE_FT",
    "DEG",
    "IDLE_THRUST_LBF",
    "MILITARY_THRUST_LBF",
    "RAD2DEG",
    "SPOOL_SECONDS",
    "THRUST_LAPSE",
    "HarvParams",
    "air_data",
    "atmosphere",
    "body_to_wind",
    "default_params",
    "density",
    "euler",
    "flight_outputs",
    "integrate",
    "plant_step",
    "rate_bounds",
    "rate_limited",
    "rk4",
    "saturate",
    "state_derivative",
    "surface_bounds",
    "wind_axis_derivatives",
    "wind_to_body",
]
