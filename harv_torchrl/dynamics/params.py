"""Airframe constants and the HARV aerodynamic table, in one typed container.

Source: ``harv_torchrl/data/harv_aero.json`` (see ``docs/DATA.md`` for provenance and the three
corrected columns). Mass data: NASA TM-107601 / CR-194838 via a public HARV MATLAB model.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from functools import cache
from importlib import resources

import torch

DEG: float = 3.141592653589793 / 180.0
RAD2DEG: float = 180.0 / 3.141592653589793

#: Default engine thrust in the spin scenario: flight idle, both F404 engines (documented
#: assumption; the paper holds throttle constant and does not give the value).
IDLE_THRUST_LBF: float = 1000.0
#: Military (full dry) power, both engines, sea-level static: 2 x 10,700 lbf for the F404-GE-400
#: (published engine rating). The throttle option (``HarvSpinEnv(throttle=True)``) lapses it with
#: density, ``(rho / rho_0) ** 0.7``, a textbook turbofan approximation (an assumption, not NASA
#: HARV data).
MILITARY_THRUST_LBF: float = 21_400.0
THRUST_LAPSE: float = 0.7
#: Idle to military power, s (an F404 spools up in about 4 s; a rate limit on the throttle
#: when ``actuator="rate_limited"``).
SPOOL_SECONDS: float = 4.0


@dataclass(frozen=True)
class HarvParams:
    """Physical parameters of the plant; every field is a tensor broadcastable over the batch.

    Shapes: scalars are ``()`` or ``(...)`` (one value per aircraft); ``table`` is ``(27, 33)``
    (alpha breakpoints x columns, per-degree derivatives); ``coef_scale`` multiplies the
    interpolated table columns and is ``()`` or ``(..., 33)`` (used for robustness studies).
    Units: ft, slug, slug*ft^2, s.
    """

    alpha_deg: torch.Tensor  # (27,) breakpoints, uniform 4 deg steps from -14 deg
    table: torch.Tensor  # (27, 33)
    coef_scale: torch.Tensor  # () or (..., 33)
    S: torch.Tensor
    b: torch.Tensor
    cbar: torch.Tensor
    mass: torch.Tensor
    Ixx: torch.Tensor
    Iyy: torch.Tensor
    Izz: torch.Tensor
    Ixz: torch.Tensor
    xref: torch.Tensor
    zref: torch.Tensor
    g: torch.Tensor
    principal_axes: bool = False  # True reproduces the paper's form (Ixz dropped)

    def to(self, device=None, dtype=None) -> HarvParams:
        """Copy to ``device`` / floating ``dtype``."""
        changes = {
            f.name: getattr(self, f.name).to(device=device, dtype=dtype)
            for f in dataclasses.fields(self)
            if isinstance(getattr(self, f.name), torch.Tensor)
        }
        return dataclasses.replace(self, **changes)

    def replace(self, **changes) -> HarvParams:
        """Return a copy with fields replaced; floats become tensors of the table's dtype."""
        ref = self.table
        conv = {
            k: (
                v
                if isinstance(v, (torch.Tensor, bool))
                else torch.tensor(v, dtype=ref.dtype, device=ref.device)
            )
            for k, v in changes.items()
        }
        return dataclasses.replace(self, **conv)

    @property
    def dtype(self) -> torch.dtype:
        return self.table.dtype

    @property
    def device(self) -> torch.device:
        return self.table.device


@cache
def load_table() -> dict:
    """The raw JSON table shipped with the package."""
    with resources.files("harv_torchrl.data").joinpath("harv_aero.json").open() as fh:
        return json.load(fh)


@cache
def column_names() -> tuple[str, ...]:
    """Table column names, in the order of ``HarvParams.table``'s last dimension."""
    return tuple(load_table()["columns"].keys())


def column(name: str) -> int:
    """Index of a table column, with a clear error for an unknown name."""
    names = column_names()
    if name not in names:
        raise KeyError(f"unknown aero column {name!r}; columns are {', '.join(names)}")
    return names.index(name)


def surface_limits_rad() -> dict[str, tuple[float, float]]:
    """Actuator position limits (paper section IV): stabilator, aileron, rudder, in radians."""
    lim = load_table()["surface_limits_deg"]
    return {k: (v[0] * DEG, v[1] * DEG) for k, v in lim.items()}


def surface_rate_limits_radps() -> dict[str, float]:
    """HARV surface rate limits, rad/s (stabilator, aileron, rudder)."""
    return {k: v * DEG for k, v in load_table()["surface_rate_limits_degps"].items()}


def default_params(
    *,
    dtype: torch.dtype = torch.float64,
    device: torch.device | str | None = None,
    principal_axes: bool = False,
) -> HarvParams:
    """The nominal HARV parameters as tensors of ``dtype`` on ``device``."""
    raw = load_table()
    a = raw["airframe"]
    alpha = torch.tensor(raw["alpha_deg"], dtype=torch.float64)
    steps = alpha.diff()
    if not torch.allclose(steps, torch.full_like(steps, 4.0)):
        raise ValueError("harv_aero.json: alpha breakpoints must be uniform 4 deg steps")
    table = torch.tensor(list(raw["columns"].values()), dtype=torch.float64).T.contiguous()

    def t(x: float) -> torch.Tensor:
        return torch.tensor(x, dtype=dtype, device=device)

    return HarvParams(
        alpha_deg=alpha.to(dtype=dtype, device=device),
        table=table.to(dtype=dtype, device=device),
        coef_scale=t(1.0),
        S=t(a["S_ft2"]),
        b=t(a["b_ft"]),
        cbar=t(a["cbar_ft"]),
        mass=t(a["mass_slug"]),
        Ixx=t(a["Ixx_slugft2"]),
        Iyy=t(a["Iyy_slugft2"]),
        Izz=t(a["Izz_slugft2"]),
        Ixz=t(a["Ixz_slugft2"]),
        xref=t(a["xref_ft"]),
        zref=t(a["zref_ft"]),
        g=t(a["g_ftps2"]),
        principal_axes=principal_axes,
    )
