"""Where each episode starts: handover states, surfaces, targets and episode lengths.

:class:`ResetSampler` holds the banks a reset mode draws from (the spin handovers, the
departures, a user's fixed states) and draws from them with the env's generator, so a seed
fixes every reset.
"""

from __future__ import annotations

import torch

from ..dynamics import body_to_wind, wind_to_body
from ..dynamics.state import PAPER_STATE, POS, TARGET
from .aircraft import sample_airframes
from .departures import departure_bank
from .initial_conditions import S0_NOISE_STD, sample_upsets, spin_bank
from .options import EnvOptions
from .seed import PRO_SPIN_SURFACES


class ResetSampler:
    """Draws ``(N, 13)`` body states and their ``(N, 3)`` starting surfaces for the reset mode
    of ``opts``; ``rng`` is the env's generator (set by the env on seeding)."""

    def __init__(
        self,
        opts: EnvOptions,
        *,
        initial_states: torch.Tensor | None,
        initial_surfaces: torch.Tensor | None,
        dtype: torch.dtype,
        device,
    ) -> None:
        n, mode = opts.num_envs, opts.reset_mode
        if mode == "states" and (initial_states is None or tuple(initial_states.shape) != (n, 13)):
            got = None if initial_states is None else tuple(initial_states.shape)
            raise ValueError(
                f"reset_mode='states' needs initial_states of shape ({n}, 13) "
                f"body states, got {got}"
            )
        self.opts, self.dtype, self.device = opts, dtype, device
        self.rng: torch.Generator | None = None
        self._pro_spin = torch.tensor(PRO_SPIN_SURFACES, dtype=dtype, device=device)
        self._noise_std = torch.tensor(S0_NOISE_STD, dtype=dtype, device=device)
        self._stagger_pending = opts.stagger_start
        self._bank = self._dep_bank = self._dep_surfaces = self._given = None
        self._reference: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None
        self._reference_share = 0.0
        if mode in ("spin", "mixed"):
            noise = tuple(v * opts.bank_noise for v in S0_NOISE_STD)
            self._bank = spin_bank(
                opts.bank_size,
                hold=opts.hold_seconds,
                dt=opts.dt,
                noise=noise,
                dtype=dtype,
                device=device,
            )
        if mode in ("departure", "mixed"):
            x, u = departure_bank(
                opts.departure_bank_size,
                opts.departures,
                seed=opts.departure_seed,
                dt=opts.dt,
                dtype=dtype,
                device=device,
            )
            self._dep_bank, self._dep_surfaces = x, u[:, :3]
        if mode == "states":
            self._given = initial_states.to(dtype=dtype, device=device)
            self._given_surfaces = (
                torch.zeros(n, 3, dtype=dtype, device=device)
                if initial_surfaces is None
                else initial_surfaces.to(dtype=dtype, device=device).expand(n, 3)
            )

    def state(self, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Initial body states ``(n, 13)`` and the surfaces they start with ``(n, 3)``."""
        dt, dev, mode = self.dtype, self.device, self.opts.reset_mode
        zeros = torch.zeros(n, 3, dtype=dt, device=dev)
        if mode == "states":
            return self._given.clone(), self._given_surfaces.clone()
        if mode == "upset":
            return sample_upsets(n, self.rng, self.opts.upsets, dtype=dt, device=dev), zeros
        if mode == "departure":
            return self._departures(n)
        if mode == "spin":
            return self._spins(n), self._pro_spin.expand(n, 3).clone()
        w = self.opts.mixture_weights
        weights = torch.tensor(w, dtype=torch.float64, device=dev) / sum(w)
        src = torch.multinomial(weights, n, replacement=True, generator=self.rng)
        x_s, x_d = self._spins(n), self._departures(n)
        x_u = sample_upsets(n, self.rng, self.opts.upsets, dtype=dt, device=dev)
        pick = [(src == i)[:, None] for i in range(3)]  # MIXTURE_SOURCES order
        x = torch.where(pick[0], x_s, torch.where(pick[1], x_d[0], x_u))
        u = torch.where(pick[0], self._pro_spin.expand(n, 3), torch.where(pick[1], x_d[1], zeros))
        return x, u

    def set_reference(
        self,
        states: torch.Tensor,
        surfaces: torch.Tensor,
        targets: torch.Tensor,
        share: float,
    ) -> None:
        """Start a ``share`` of the episodes (each reset independently) from one of the given
        ``(M, 13)`` body states, with its ``(M, 3)`` surfaces and ``(M, 3)`` target, drawn
        uniformly (reference state initialisation: states along demonstrated recoveries,
        Peng et al., DeepMimic, SIGGRAPH 2018; Nair et al., ICRA 2018). The airframe and the
        episode length are drawn as for any reset. ``share`` 0 turns it off."""
        if not 0.0 <= share <= 1.0:
            raise ValueError(f"the reference states' share must be in [0, 1], got {share}")
        m = states.shape[0]
        shapes = (tuple(states.shape), tuple(surfaces.shape), tuple(targets.shape))
        if shapes != ((m, 13), (m, 3), (m, 3)) or (m == 0 and share > 0):
            raise ValueError(
                "reference states must be (M, 13) body states with (M, 3) surfaces and (M, 3) "
                f"targets, M > 0; got {shapes}"
            )
        kw = {"dtype": self.dtype, "device": self.device}
        self._reference = (states.to(**kw), surfaces.to(**kw), targets.to(**kw))
        self._reference_share = float(share)

    @property
    def reference_states(self) -> torch.Tensor | None:
        """The ``(M, 13)`` reference body states (:meth:`set_reference`), or None."""
        return None if self._reference is None else self._reference[0]

    @property
    def reference_share(self) -> float:
        """The share of the resets that start from a reference state (0: none)."""
        return self._reference_share

    def reference(
        self, x: torch.Tensor, surfaces: torch.Tensor, target: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The drawn ``x``, ``surfaces`` and ``target`` with each row replaced, with
        probability ``share``, by a reference state (:meth:`set_reference`); unchanged, and no
        draw made, without one."""
        if self._reference is None or self._reference_share <= 0:
            return x, surfaces, target
        n = x.shape[0]
        take = torch.rand(n, generator=self.rng, device=self.device) < self._reference_share
        ref_x, ref_u, ref_t = self._reference
        idx = torch.randint(ref_x.shape[0], (n,), generator=self.rng, device=self.device)
        t = take[:, None]
        return (
            torch.where(t, ref_x[idx], x),
            torch.where(t, ref_u[idx], surfaces),
            torch.where(t, ref_t[idx], target),
        )

    def target(self, n: int) -> torch.Tensor:
        """``(n, 3)`` [alpha_d, beta_d, mu_d]: alpha_d fixed or uniform in its range, 0, 0."""
        target = torch.zeros(n, 3, dtype=self.dtype, device=self.device)
        i = TARGET.index("alpha_d")
        if self.opts.target_alpha is None:
            lo, hi = self.opts.target_alpha_range
            u = torch.rand(n, generator=self.rng, device=self.device, dtype=self.dtype)
            target[:, i] = lo + (hi - lo) * u
        else:
            target[:, i] = self.opts.target_alpha
        return target

    def airframes(self, n: int, base) -> dict:
        """Per-aircraft airframe factors and idle thrust (:func:`.aircraft.sample_airframes`,
        ``opts.param_spread`` around the plant ``base``)."""
        o = self.opts
        return sample_airframes(
            n, base, o.param_spread, o.thrust, self.rng, dtype=self.dtype, device=self.device
        )

    def time_limits(self, n: int) -> torch.Tensor:
        """Episode lengths ``(n, 1)`` in control periods: ``max_seconds``, or for the first
        reset with ``stagger_start`` uniform in [1, that]."""
        full = self.opts.periods(self.opts.max_seconds)
        limit = torch.full((n, 1), float(full), dtype=self.dtype, device=self.device)
        if self._stagger_pending:
            self._stagger_pending = False
            limit = torch.randint(1, full + 1, (n, 1), generator=self.rng, device=self.device).to(
                self.dtype
            )
        return limit

    def _departures(self, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        idx = torch.randint(self._dep_bank.shape[0], (n,), generator=self.rng, device=self.device)
        return self.perturb(self._dep_bank[idx]), self._dep_surfaces[idx]

    def _spins(self, n: int) -> torch.Tensor:
        idx = torch.randint(self._bank.shape[0], (n,), generator=self.rng, device=self.device)
        return self.perturb(self._bank[idx])

    def perturb(self, x: torch.Tensor) -> torch.Tensor:
        """``handover_noise`` x :data:`S0_NOISE_STD` Gaussian noise on the wind-axis state
        [V .. gamma]; heading, altitude and position kept."""
        if self.opts.handover_noise <= 0:
            return x
        xw = body_to_wind(x)
        k = len(PAPER_STATE)
        eps = torch.randn(x.shape[0], k, generator=self.rng, device=self.device, dtype=self.dtype)
        xw = torch.cat(
            (xw[:, :k] + self.opts.handover_noise * self._noise_std * eps, xw[:, k:]), -1
        )
        return torch.cat((wind_to_body(xw)[:, : POS.start], x[:, POS]), -1)
