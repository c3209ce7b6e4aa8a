"""Recovery metrics of simulated trajectories: pure, batched functions of tensors.

Inputs share a time axis of T samples, the first one at handover, with any leading batch dims:
``t`` ``(T,)`` s; ``outputs`` ``(..., T, 13)`` plant outputs in the layout of
:data:`~harv_torchrl.dynamics.state.OUTPUTS` (ft/s, rad, rad/s, ft); ``surfaces`` ``(..., T, 3)``
rad; ``target`` ``(..., 3)`` [alpha_d, beta_d, mu_d] rad; ``alive`` ``(..., T)`` bool, False from
the sample after the episode ended (ground impact, envelope exit), so nothing after it counts.

Definitions (the env's bookkeeping, :mod:`harv_torchrl.envs.terms`, written on whole arrays):

- recovered condition at sample k: |omega| < 0.17 rad/s, |alpha - alpha_d| < 2 deg,
  |beta - beta_d| < 2 deg, |wrap(mu - mu_d)| < 5 deg (:class:`RecoveryCriteria`);
- ``recovered``: the condition holds at every sample k..k+n with n = round(hold_s / dt), all alive;
  the first such k is the recovery sample k*;
- ``time_to_recover_s`` = t[k*] - t[0]; ``altitude_lost_ft`` = h[0] - h[k*] (NaN if not recovered:
  the aircraft may keep gliding down at idle thrust after k*, which does not count);
- ``pullout_altitude_lost_ft`` = h[0] - h[j], j the first sample from k* on where the flight path
  stops descending (gamma >= 0): the altitude at the bottom of the pull-out (NaN if the aircraft
  never levels off in the flight, as an idle-thrust glide never does; with the throttle option
  it can);
- ``min_altitude_ft``, ``peak_rate_rad_s`` (max |omega|_2), ``peak_load_factor_g`` (max normal
  load factor n_z, see :func:`normal_load_factor`) over the alive samples;
- ``control_effort`` = sum_k |u_k|^2 (t[k+1] - t[k]) over alive intervals (rad^2 s, left Riemann
  sum of the integral of u^2);
- ``control_total_variation`` = sum_k sum_i |u_{k+1,i} - u_{k,i}| over alive intervals (rad), the
  chattering measure, over the whole flight (after the recovery too);
- ``control_hf_share``: the share of the surface deflections' power above :data:`HF_HZ` (1 Hz):
  the one-sided power spectrum of u_i minus its mean over the alive samples (zero where not
  alive), summed over the three surfaces (NaN if the surfaces never move). A pull-out, a few
  clean switches or surface work in phase with a spin's 2-3 s oscillation put nearly all of it
  below 1 Hz (a single step over a 90 s flight: 0.4 %); chatter at the control rate
  (alternating commands, 5 Hz at 0.1 s) puts it above;
- ``control_rate_after_recovery_rad_s`` = the mean of sum_i |du_i/dt| over the alive intervals
  from k* on (NaN if not recovered): what the surfaces still do once the aircraft is recovered;
- ``final_*``: errors at the last alive sample.
"""

from __future__ import annotations

import math

import torch

from ..dynamics import HarvParams, aero, density
from ..dynamics.frames import air_data
from ..dynamics.state import OUT, OUT_RATES, RATES, TARGET, VEL, H
from ..envs.terms import RecoveryCriteria, recovery_errors, within, wrap_angle

METRIC_KEYS: tuple[str, ...] = (
    "recovered",
    "time_to_recover_s",
    "altitude_lost_ft",
    "pullout_altitude_lost_ft",
    "min_altitude_ft",
    "peak_rate_rad_s",
    "peak_load_factor_g",
    "control_effort",
    "control_total_variation",
    "control_hf_share",
    "control_rate_after_recovery_rad_s",
    "final_alpha_err_rad",
    "final_beta_err_rad",
    "final_mu_err_rad",
    "final_rate_rad_s",
)

#: Frequency (Hz) above which the surfaces' power counts as high-frequency (``control_hf_share``).
HF_HZ: float = 1.0


def hf_share(
    u: torch.Tensor, alive: torch.Tensor, dt: float, cutoff_hz: float = HF_HZ
) -> torch.Tensor:
    """Share of the power of ``u`` ``(..., T, C)`` (uniform samples ``dt`` s apart; each
    channel minus its mean over the ``alive`` ``(..., T)`` samples, zero elsewhere) above
    ``cutoff_hz``, over the one-sided spectrum of each channel summed over channels; ``(...)``,
    NaN where the signal is constant throughout."""
    n = u.shape[-2]
    if n == 0:
        return torch.full(u.shape[:-2], math.nan, dtype=u.dtype, device=u.device)
    w = alive.unsqueeze(-1)
    mean = torch.where(w, u, 0.0).sum(-2, keepdim=True) / w.sum(-2, keepdim=True).clamp_min(1)
    x = torch.where(w, u - mean, 0.0)
    power = torch.fft.rfft(x, dim=-2).abs().square().sum(-1)  # (..., n // 2 + 1)
    freq = torch.fft.rfftfreq(n, d=dt, device=u.device)
    # one-sided: every bin but DC (and Nyquist for even n) stands for two of the full spectrum
    weight = torch.full_like(freq, 2.0, dtype=u.dtype)
    weight[0] = 1.0
    if n % 2 == 0:
        weight[-1] = 1.0
    total = (power * weight).sum(-1)
    high = (power * weight * (freq > cutoff_hz)).sum(-1)
    # "constant": a residual of rounding (1e-12 of the deflections' scale) is no signal
    floor = 1e-20 * (x.abs().amax((-1, -2)) + 1.0) ** 2 * n
    share = high / total.clamp_min(torch.finfo(u.dtype).tiny)
    return torch.where(total > floor, share, math.nan)


def normal_load_factor(
    x: torch.Tensor,
    surfaces: torch.Tensor,
    params: HarvParams,
) -> torch.Tensor:
    """n_z (g) of body states ``(..., 13)``: the aerodynamic force along body -z over weight,
    ``n_z = (L cos(alpha) + D sin(alpha)) / (m g)`` (thrust is along body x and adds nothing);
    1 in level flight, positive pulling up."""
    V, alpha, beta = air_data(x[..., VEL])
    qbar = 0.5 * density(x[..., H]) * V**2
    c = aero.coefficients(alpha, beta, V, x[..., RATES], surfaces, params)
    f = aero.loads(c, alpha, qbar, params)
    return (f.L * torch.cos(alpha) + f.D * torch.sin(alpha)) / (params.mass * params.g)


def recovered_condition(
    outputs: torch.Tensor, target: torch.Tensor, criteria: RecoveryCriteria = RecoveryCriteria()
) -> torch.Tensor:
    """``(..., T)`` bool: the recovered condition at every sample
    (:func:`~harv_torchrl.envs.terms.within` its margins)."""
    return within(recovery_errors(outputs, target, criteria).unbind(-1))


def recovery_index(cond: torch.Tensor, hold_samples: int) -> torch.Tensor:
    """``(...)`` int64: first k with ``cond[..., k : k + hold_samples + 1]`` all True, else -1."""
    T = cond.shape[-1]
    w = hold_samples + 1
    if T < w:
        return torch.full(cond.shape[:-1], -1, dtype=torch.int64, device=cond.device)
    held = cond.unfold(-1, w, 1).all(-1)  # (..., T - w + 1)
    first = held.to(torch.int64).argmax(-1)
    return torch.where(held.any(-1), first, torch.full_like(first, -1))


def trajectory_metrics(
    t: torch.Tensor,
    outputs: torch.Tensor,
    surfaces: torch.Tensor,
    target: torch.Tensor,
    *,
    alive: torch.Tensor | None = None,
    load_factor: torch.Tensor | None = None,
    criteria: RecoveryCriteria = RecoveryCriteria(),
) -> dict[str, torch.Tensor]:
    """Every :data:`METRIC_KEYS` entry as a ``(...)`` tensor (``recovered`` bool, others float;
    NaN where undefined). ``load_factor`` ``(..., T)`` g, NaN metric if not given."""
    batch = outputs.shape[:-2]
    if alive is None:
        alive = torch.ones(outputs.shape[:-1], dtype=torch.bool, device=outputs.device)
    dt = float(t[1] - t[0]) if t.numel() > 1 else 1.0
    cond = recovered_condition(outputs, target, criteria) & alive
    k = recovery_index(cond, round(criteria.hold_s / dt))
    rec = k >= 0
    kc = k.clamp_min(0).unsqueeze(-1)
    h = outputs[..., OUT["h"]]
    nan = torch.full(batch, math.nan, dtype=outputs.dtype, device=outputs.device)
    t_rec = torch.where(rec, t.to(outputs.dtype)[kc.squeeze(-1)] - t[0], nan)
    h_rec = torch.where(rec, h[..., 0] - h.gather(-1, kc).squeeze(-1), nan)

    T = outputs.shape[-2]
    after = torch.arange(T, device=outputs.device) >= kc
    level = after & alive & (outputs[..., OUT["gamma"]] >= 0) & rec.unsqueeze(-1)
    j = level.to(torch.int64).argmax(-1, keepdim=True)
    h_pull = torch.where(level.any(-1), h[..., 0] - h.gather(-1, j).squeeze(-1), nan)

    inf = torch.tensor(math.inf, dtype=outputs.dtype, device=outputs.device)
    rate = outputs[..., OUT_RATES].norm(dim=-1)
    both = alive[..., 1:] & alive[..., :-1]
    du = (surfaces[..., 1:, :] - surfaces[..., :-1, :]).abs().sum(-1)
    post = both & (torch.arange(T - 1, device=outputs.device) >= kc)
    n_post = post.sum(-1)
    rate_post = torch.where(post, du / dt, 0.0).sum(-1) / n_post.clamp_min(1)
    effort = (surfaces[..., :-1, :] ** 2).sum(-1) * (t[1:] - t[:-1]).to(outputs.dtype)
    last = alive.to(torch.int64).cumsum(-1).argmax(-1, keepdim=True)
    final = outputs.gather(-2, last.unsqueeze(-1).expand(*batch, 1, outputs.shape[-1]))
    final = final.squeeze(-2)
    nz = torch.where(alive, load_factor, -inf).amax(-1) if load_factor is not None else nan
    return {
        "recovered": rec,
        "time_to_recover_s": t_rec,
        "altitude_lost_ft": h_rec,
        "pullout_altitude_lost_ft": h_pull,
        "min_altitude_ft": torch.where(alive, h, inf).amin(-1),
        "peak_rate_rad_s": torch.where(alive, rate, -inf).amax(-1),
        "peak_load_factor_g": nz,
        "control_effort": torch.where(both, effort, 0.0).sum(-1),
        "control_total_variation": torch.where(both, du, 0.0).sum(-1),
        "control_hf_share": hf_share(surfaces, alive, dt),
        "control_rate_after_recovery_rad_s": torch.where(rec & (n_post > 0), rate_post, nan),
        "final_alpha_err_rad": final[..., OUT["alpha"]] - target[..., TARGET.index("alpha_d")],
        "final_beta_err_rad": final[..., OUT["beta"]] - target[..., TARGET.index("beta_d")],
        "final_mu_err_rad": wrap_angle(final[..., OUT["mu"]] - target[..., TARGET.index("mu_d")]),
        "final_rate_rad_s": final[..., OUT_RATES].norm(dim=-1),
    }


def json_safe(row: dict) -> dict:
    """``row`` with non-finite floats as ``None`` (JSON has no NaN or infinity)."""
    return {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in row.items()}
