"""State and control layouts: the one place that names every vector entry and its unit.

The plant integrates a *body-axis* state (singularity-free: quaternion attitude, body velocity)::

    x = [u, v, w,  p, q, r,  e0, e1, e2, e3,  north, east, h]      shape (..., 13)
         ft/s      rad/s     unit quaternion   ft     ft    ft (altitude, up)

The quaternion ``e = (e0, e1, e2, e3)`` (scalar first, Hamilton convention) rotates body-frame
vectors into the North-East-Down frame. The wind-axis state of the paper, extended with heading and
altitude, is::

    x_w = [V, alpha, beta, p, q, r, mu, gamma, chi, h]            shape (..., 10)
           ft/s rad  rad   rad/s    rad rad   rad  ft

Controls, as the plant sees them (all surfaces in radians, thrust in pounds-force)::

    u = [de, da, dr, T]                                           shape (..., 4)

``de`` is the symmetric stabilator (trailing edge down positive), ``da`` the aileron, ``dr`` the
rudder.
"""

from __future__ import annotations

from typing import Final

BODY_STATE: Final = (
    "u",
    "v",
    "w",
    "p",
    "q",
    "r",
    "e0",
    "e1",
    "e2",
    "e3",
    "north",
    "east",
    "h",
)
BODY_UNITS: Final = (
    "ft/s",
    "ft/s",
    "ft/s",
    "rad/s",
    "rad/s",
    "rad/s",
    "-",
    "-",
    "-",
    "-",
    "ft",
    "ft",
    "ft",
)
WIND_STATE: Final = ("V", "alpha", "beta", "p", "q", "r", "mu", "gamma", "chi", "h")
WIND_UNITS: Final = ("ft/s", "rad", "rad", "rad/s", "rad/s", "rad/s", "rad", "rad", "rad", "ft")
CONTROLS: Final = ("de", "da", "dr", "T")
CONTROL_UNITS: Final = ("rad", "rad", "rad", "lbf")

#: The paper's eight independent states (section II), the trim/continuation state.
PAPER_STATE: Final = WIND_STATE[:8]

#: Outputs computed from a body state by :func:`harv_torchrl.dynamics.outputs.flight_outputs`.
OUTPUTS: Final = (
    "V",
    "alpha",
    "beta",
    "p",
    "q",
    "r",
    "mu",
    "gamma",
    "chi",
    "phi",
    "theta",
    "psi",
    "h",
)

NB: Final = len(BODY_STATE)
NW: Final = len(WIND_STATE)
NU: Final = len(CONTROLS)

# Slices into the body state.
VEL: Final = slice(0, 3)
RATES: Final = slice(3, 6)
QUAT: Final = slice(6, 10)
POS: Final = slice(10, 13)
H: Final = 12

#: Index of each :data:`OUTPUTS` entry (``y[..., OUT["h"]]``).
OUT: Final = {name: i for i, name in enumerate(OUTPUTS)}
#: Slice of the body rates (p, q, r) inside :data:`OUTPUTS`.
OUT_RATES: Final = slice(OUT["p"], OUT["r"] + 1)
#: The flight outputs a policy observes (the first eight :data:`OUTPUTS`).
OBSERVED: Final = OUTPUTS[:8]
#: The recovery target [alpha_d, beta_d, mu_d] (rad), the env's ``"target"``.
TARGET: Final = ("alpha_d", "beta_d", "mu_d")
#: The env's ``"observation"``: the observed outputs, then the target; with the throttle option
#: the throttle setting (0..1) is appended (:func:`observation_layout`).
OBSERVATION: Final = (*OBSERVED, *TARGET)
#: The critic's ``"privileged"`` input: the clean observation, altitude (ft) and the recovered
#: latch (0/1).
PRIVILEGED_EXTRA: Final = ("h", "recovered")
#: Units of :data:`OBSERVATION` entries (and ``throttle``).
OBSERVATION_UNITS: Final = {
    **dict(zip(OUTPUTS, ("ft/s", "rad", "rad", "rad/s", "rad/s", "rad/s", "rad", "rad"))),
    "alpha_d": "rad",
    "beta_d": "rad",
    "mu_d": "rad",
    "throttle": "0..1",
}
#: Index of each :data:`OBSERVATION` entry (``obs[..., OBS["alpha_d"]]``).
OBS: Final = {name: i for i, name in enumerate(OBSERVATION)}
#: Index of each :data:`BODY_STATE` entry (``x[..., BODY["w"]]``).
BODY: Final = {name: i for i, name in enumerate(BODY_STATE)}


def observation_layout(throttle: bool = False) -> tuple[str, ...]:
    """Names of the ``"observation"`` entries (with the throttle option: ``throttle`` last)."""
    return (*OBSERVATION, "throttle") if throttle else OBSERVATION


def privileged_layout(throttle: bool = False) -> tuple[str, ...]:
    """Names of the ``"privileged"`` entries (the critic's input)."""
    return (*observation_layout(throttle), *PRIVILEGED_EXTRA)
