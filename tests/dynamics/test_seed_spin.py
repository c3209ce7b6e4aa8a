"""Contracts of the seed spin scenario (``docs/MODEL.md`` section 5).

s0 = [V, alpha, beta, p, q, r, mu, gamma] = [0.186*1116 ft/s, 1.2375, 0.0382, -0.6163, 0.1784,
-1.4645 rad/s, -1.3508, -1.5075 rad], chi = 0, h0 = 15,000 ft, RK4 at dt = 0.01 s, idle thrust.
With pro-spin controls (stabilator -25 deg, aileron and rudder neutral) the aircraft must stay in
the spin for the 30 s hold; with every surface neutral the spin must die out on its own.

Both cases run as one batch of two aircraft. The plant is dominated by per-op overhead at this
size (~200 small ops per derivative), so the step is replayed through a TorchScript trace when
one is available, which runs the same kernels about 2-3x faster; the test first checks that the
replayed step equals the eager one.
"""

from __future__ import annotations

import warnings

import pytest
import torch

from harv_torchrl.dynamics import (
    DEG,
    IDLE_THRUST_LBF,
    default_params,
    flight_outputs,
    plant_step,
    wind_to_body,
)

DT = 0.01
HOLD_S = 30.0
RECOVERY_WINDOW_S = 45.0
CHUNK = 100  # steps between checks for the neutral case's recovery

S0 = [0.186 * 1116.0, 1.2375, 0.0382, -0.6163, 0.1784, -1.4645, -1.3508, -1.5075, 0.0, 15_000.0]
PRO_SPIN, NEUTRAL = 0, 1


def make_step(x, u, params):
    """``x -> plant_step(x, u, params, DT)``, traced when TorchScript is available."""

    def step(x_):
        return plant_step(x_, u, params, DT)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return torch.jit.trace(step, (x,), check_trace=False)
    except (AttributeError, RuntimeError):
        return step


@pytest.fixture(scope="module")
def seed_spin():
    """Outputs ``(steps + 1, 2, 13)`` (flight_outputs order) of both cases from s0.

    Runs the 30 s hold for both, then continues (still batched) until the neutral case has
    recovered or 45 s have passed.
    """
    params = default_params()
    x0 = wind_to_body(torch.tensor([S0, S0], dtype=torch.float64))
    u = torch.tensor(
        [[-25.0 * DEG, 0.0, 0.0, IDLE_THRUST_LBF], [0.0, 0.0, 0.0, IDLE_THRUST_LBF]],
        dtype=torch.float64,
    )
    with torch.no_grad():
        step = make_step(x0, u, params)
        torch.testing.assert_close(step(x0), plant_step(x0, u, params, DT), rtol=1e-14, atol=0.0)
        states = [x0]
        x = x0
        for _ in range(round(HOLD_S / DT)):
            x = step(x)
            states.append(x)
        while len(states) - 1 < round(RECOVERY_WINDOW_S / DT):
            if recovered(flight_outputs(torch.stack(states[-CHUNK:]))[:, NEUTRAL]).any():
                break
            for _ in range(CHUNK):
                x = step(x)
                states.append(x)
        return flight_outputs(torch.stack(states))


def recovered(out: torch.Tensor) -> torch.Tensor:
    """|omega| < 0.17 rad/s (the paper's phase switch) and alpha < 15 deg, per time step."""
    return (torch.linalg.vector_norm(out[..., 3:6], dim=-1) < 0.17) & (out[..., 1] < 15.0 * DEG)


def test_seed_state_maps_to_the_papers_spin_conditions():
    out = flight_outputs(wind_to_body(torch.tensor([S0], dtype=torch.float64)))[0]
    # V = 0.186*1116 = 207.58 ft/s, alpha = 1.2375 rad = 70.9 deg, |omega| =
    # sqrt(0.6163^2 + 0.1784^2 + 1.4645^2) = 1.599 rad/s.
    assert out[0].item() == pytest.approx(207.576, rel=1e-12)
    assert out[1].item() / DEG == pytest.approx(70.90, abs=0.01)
    assert torch.linalg.vector_norm(out[3:6]).item() == pytest.approx(1.599, abs=1e-3)
    torch.testing.assert_close(
        out[[0, 1, 2, 3, 4, 5, 6, 7, 8, 12]],
        torch.tensor(S0, dtype=torch.float64),
        rtol=1e-12,
        atol=1e-12,
    )


def test_pro_spin_controls_hold_the_aircraft_in_the_spin_for_30_s(seed_spin):
    hold = seed_spin[: round(HOLD_S / DT) + 1, PRO_SPIN]
    alpha_deg = hold[:, 1] / DEG
    omega = torch.linalg.vector_norm(hold[:, 3:6], dim=-1)
    assert alpha_deg.min().item() > 45.0, alpha_deg.min()
    assert omega[-1].item() > 1.0, omega[-1]
    # A spin descends: the 30 s cost several thousand feet but the run stays airborne.
    assert 0.0 < hold[-1, 12].item() < 15_000.0 - 3_000.0


def test_with_neutral_surfaces_the_spin_stops_on_its_own_within_45_s(seed_spin):
    neutral = seed_spin[:, NEUTRAL]
    assert len(neutral) - 1 <= round(RECOVERY_WINDOW_S / DT)
    done = recovered(neutral)
    assert done.any(), "neutral-surface spin did not decay within 45 s"
    # It is a spin to begin with: not recovered during the first 10 s.
    assert not done[: round(10.0 / DT)].any()
