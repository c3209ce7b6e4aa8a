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
    "u", "v", "w", "p", "q", "r", "e0", "e1", "e2", "e3", "north", "east", "h",
)
BODY_UNITS: Final = (
    "ft/s", "ft/s", "ft/s", "rad/s", "rad/s", "rad/s", "-", "-", "-", "-", "ft", "ft", "ft",
)
WIND_STATE: Final = ("V", "alpha", "beta", "p", "q", "r", "mu", "gamma", "chi", "h")
WIND_UNITS: Final = ("ft/s", "rad", "rad", "rad/s", "rad/s", "rad/s", "rad", "rad", "rad", "ft")
CONTROLS: Final = ("de", "da", "dr", "T")
CONTROL_UNITS: Final = ("rad", "rad", "rad", "lbf")

#: The paper's eight independent states (section II), the trim/continuation state.
PAPER_STATE: Final = WIND_STATE[:8]

#: Outputs computed from a body state by :func:`harv_torchrl.dynamics.outputs.flight_outputs`.
OUTPUTS: Final = (
    "V", "alpha", "beta", "p", "q", "r", "mu", "gamma", "chi", "phi", "theta", "psi", "h",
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
