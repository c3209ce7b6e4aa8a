"""The sliding-mode controller recovers from the paper's seed spin.

Scenario: s0 at 15,000 ft, 30 s pro-spin hold, noise-free handover (about 7,865 ft, left flat
spin, r about -1.4 rad/s), alpha_d = 0.3 rad, ideal actuators, idle thrust, 0.05 s control period.
Criteria: the recovered condition (|omega| < 0.17 rad/s, |alpha - alpha_d| < 2 deg, |beta| < 2 deg,
|mu| < 5 deg) is reached and then held 2 s within 40 s of handover, without leaving the envelope
or hitting the ground, and the evaluation metrics agree with the env's own bookkeeping.
Measured (this plant, float32): recovered 20.35 s after handover, 4,528 ft lost.
"""

from __future__ import annotations

from harv_torchrl.controllers import make_controller
from harv_torchrl.evaluation import seed_env, simulate


def assert_recovers(name: str, seconds: float = 40.0):
    rec = simulate(seed_env(seconds=seconds), make_controller(name), stop_when_settled=True)
    m = {k: v[0] for k, v in rec.metrics().items()}
    assert bool(m["recovered"]), f"{name} did not recover: {m}"
    assert bool(rec.alive[0].all()), "episode ended (ground or envelope) before recovery"
    assert 5.0 < float(m["time_to_recover_s"]) < seconds - 2.0
    assert 1_000.0 < float(m["altitude_lost_ft"]) < 6_000.0
    assert float(m["min_altitude_ft"]) > 0.0
    assert float(m["peak_load_factor_g"]) < 7.5
    assert abs(float(m["time_to_recover_s"]) - float(rec.env_time_to_recover[0])) < 1e-3
    assert abs(float(m["altitude_lost_ft"]) - float(rec.env_altitude_lost[0])) < 0.5
    return m


def test_smc_recovers_from_the_seed_spin():
    m = assert_recovers("smc")
    assert abs(float(m["final_alpha_err_rad"])) < 0.035  # alpha settles on alpha_d
