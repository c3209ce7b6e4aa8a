"""Metrics on synthetic trajectories with hand-computed answers, and the load-factor oracle."""

from __future__ import annotations

import math

import torch

from harv_torchrl.analysis import trim_level
from harv_torchrl.dynamics import DEG, default_params, wind_to_body
from harv_torchrl.evaluation.metrics import (
    normal_load_factor,
    recovery_index,
    trajectory_metrics,
)

TARGET = torch.tensor([0.3, 0.0, 0.0], dtype=torch.float64)


def _synthetic():
    """10 samples, dt = 1 s; alpha on target, beta = mu = 0; p = 1 rad/s at k = 0, 1, 2, 5.

    Condition (|omega| < 0.17): F F F T T F T T T T. Hold 2 s = 2 samples, so a window of 3:
    k = 3 fails at k = 5, k = 6 holds 6, 7, 8 -> k* = 6.
    h = 1000 - 100 k; de = 1 at k = 1 else 0; da = 0.5 throughout; dr = 0.
    """
    t = torch.arange(10, dtype=torch.float64)
    y = torch.zeros(10, 13, dtype=torch.float64)
    y[:, 1] = 0.3
    y[[0, 1, 2, 5], 3] = 1.0
    y[:, 12] = 1000.0 - 100.0 * t
    u = torch.zeros(10, 3, dtype=torch.float64)
    u[1, 0] = 1.0
    u[:, 1] = 0.5
    return t, y, u


def test_recovery_time_altitude_loss_effort_and_total_variation():
    t, y, u = _synthetic()
    nz = torch.linspace(1.0, 2.0, 10, dtype=torch.float64)
    m = trajectory_metrics(t, y, u, TARGET, load_factor=nz)
    assert bool(m["recovered"])
    assert float(m["time_to_recover_s"]) == 6.0  # t[6] - t[0]
    assert float(m["altitude_lost_ft"]) == 600.0  # 1000 - 400
    assert float(m["min_altitude_ft"]) == 100.0  # h[9]
    assert float(m["peak_rate_rad_s"]) == 1.0
    assert float(m["peak_load_factor_g"]) == 2.0
    # effort: sum_{k=0..8} (de^2 + da^2) * 1 s = 0.25 + 1.25 + 7 * 0.25 = 3.25
    assert math.isclose(float(m["control_effort"]), 3.25)
    # total variation: |1 - 0| + |0 - 1| on de, 0 on da and dr
    assert float(m["control_total_variation"]) == 2.0
    assert float(m["final_alpha_err_rad"]) == 0.0 and float(m["final_rate_rad_s"]) == 0.0


def test_samples_after_the_episode_ended_do_not_count():
    """Same trajectory, dead from k = 8: the window 6, 7, 8 is broken, so not recovered; the
    alive samples end at k = 7 (h = 300), and only intervals k = 0..6 count:
    effort 0.25 + 1.25 + 5 * 0.25 = 2.75."""
    t, y, u = _synthetic()
    alive = torch.arange(10) < 8
    m = trajectory_metrics(t, y, u, TARGET, alive=alive)
    assert not bool(m["recovered"])
    assert math.isnan(float(m["time_to_recover_s"])) and math.isnan(float(m["altitude_lost_ft"]))
    assert float(m["min_altitude_ft"]) == 300.0
    assert math.isclose(float(m["control_effort"]), 2.75)
    assert math.isnan(float(m["peak_load_factor_g"]))  # not given


def test_metrics_batch_equals_per_trajectory():
    t, y, u = _synthetic()
    y2 = y.clone()
    y2[:, 2] = 3 * DEG  # sideslip outside the 2 deg tolerance: never recovered
    yb, ub = torch.stack((y, y2)), torch.stack((u, u))
    mb = trajectory_metrics(t, yb, ub, TARGET.expand(2, 3))
    for i, yi in enumerate((y, y2)):
        mi = trajectory_metrics(t, yi, u, TARGET)
        for k, v in mi.items():
            torch.testing.assert_close(mb[k][i], v, equal_nan=True)
    assert mb["recovered"].tolist() == [True, False]


def test_mu_error_is_wrapped_and_the_hold_needs_every_sample():
    t, y, u = _synthetic()
    y[:, 6] = 2 * math.pi - 0.01  # mu just below 360 deg: 0.6 deg from mu_d = 0
    assert float(trajectory_metrics(t, y, u, TARGET)["time_to_recover_s"]) == 6.0
    cond = torch.tensor([True, True, False, True, True, True])
    assert int(recovery_index(cond, 2)) == 3
    assert int(recovery_index(cond, 3)) == -1


def test_load_factor_in_level_trim_is_cos_alpha():
    """Level trim: body-z force balance (L cos a + D sin a) = m g cos(theta), theta = alpha."""
    tr = trim_level(600.0, 15_000.0)
    s, c = tr.state, tr.controls
    xw = torch.tensor(
        [s["V"], s["alpha"], s["beta"], s["p"], s["q"], s["r"], s["mu"], s["gamma"], 0.0, 15_000.0],
        dtype=torch.float64,
    )
    x = wind_to_body(xw)
    u = torch.tensor([c["de"], c["da"], c["dr"]], dtype=torch.float64)
    nz = normal_load_factor(x, u, default_params())
    assert math.isclose(float(nz), math.cos(s["alpha"]), rel_tol=1e-8)


def test_bottom_of_the_pull_out_is_the_first_level_sample_after_recovery():
    """The synthetic flight recovers at k* = 6 with gamma < 0 throughout: it never levels off
    (NaN). With gamma >= 0 from k = 8 on, the bottom is h[8] = 200 ft: 800 ft lost; a climb
    before recovery (k = 4) does not count."""
    t, y, u = _synthetic()
    y[:, 7] = -0.1
    m = trajectory_metrics(t, y, u, TARGET)
    assert math.isnan(float(m["pullout_altitude_lost_ft"]))
    y[4, 7] = 0.05
    y[8:, 7] = 0.02
    m = trajectory_metrics(t, y, u, TARGET)
    assert float(m["pullout_altitude_lost_ft"]) == 800.0
    # not recovered: undefined even where the flight path is level
    y[6:, 3] = 1.0
    assert math.isnan(float(trajectory_metrics(t, y, u, TARGET)["pullout_altitude_lost_ft"]))


def test_smoothness_metrics_on_the_synthetic_flight():
    """The synthetic flight (dt = 1 s, recovered at k* = 6): sampled at 1 s, its spectrum ends
    at the 0.5 Hz Nyquist frequency, so no power lies above 1 Hz (share 0). After the recovery
    (intervals 6..8) nothing moves: mean rate 0; a rudder blip there is +0.25 then -0.25 rad
    over the three 1-s intervals."""
    t, y, u = _synthetic()
    m = trajectory_metrics(t, y, u, TARGET)
    assert float(m["control_hf_share"]) == 0.0
    assert float(m["control_rate_after_recovery_rad_s"]) == 0.0
    u[7, 2] = 0.25  # a rudder blip after the recovery: |+0.25| + |-0.25| over 3 intervals
    m = trajectory_metrics(t, y, u, TARGET)
    assert math.isclose(float(m["control_rate_after_recovery_rad_s"]), 0.5 / 3)
    y[6:, 3] = 1.0  # never recovered: undefined
    assert math.isnan(
        float(trajectory_metrics(t, y, u, TARGET)["control_rate_after_recovery_rad_s"])
    )


def test_hf_share_of_a_slow_sinusoid_with_control_rate_chatter():
    """dt = 0.1 s, 40 samples (4 s, Nyquist 5 Hz): the aileron is A sin(2 pi 0.25 t), one whole
    period (all its power at 0.25 Hz), plus b (-1)^k, chatter at exactly 5 Hz. Both have zero
    mean and are orthogonal, so by Parseval the share above 1 Hz is b^2 / (A^2 / 2 + b^2); the
    total variation and the mean post-recovery rate are the sums of |du| as written below."""
    dt, n = 0.1, 40
    t = torch.arange(n, dtype=torch.float64) * dt
    sign = (-1.0) ** torch.arange(n, dtype=torch.float64)
    A, b = 0.2, 0.01
    u = torch.zeros(n, 3, dtype=torch.float64)
    u[:, 1] = A * torch.sin(2 * math.pi * 0.25 * t) + b * sign
    y = torch.zeros(n, 13, dtype=torch.float64)
    y[:, 1] = 0.3  # on target throughout: recovered at k* = 0 (hold 0.5 s)
    m = trajectory_metrics(t, y, u, TARGET)
    share = b**2 / (A**2 / 2 + b**2)
    assert math.isclose(float(m["control_hf_share"]), share, rel_tol=1e-9)
    du = u[1:, 1] - u[:-1, 1]
    assert math.isclose(float(m["control_total_variation"]), float(du.abs().sum()), rel_tol=1e-12)
    assert float(m["time_to_recover_s"]) == 0.0
    rate = float(du.abs().sum()) / (n - 1) / dt
    assert math.isclose(float(m["control_rate_after_recovery_rad_s"]), rate, rel_tol=1e-12)
    # each alone: the slow sinusoid has nothing above 1 Hz, the chatter everything
    for amp_a, amp_b, expected in ((A, 0.0, 0.0), (0.0, b, 1.0)):
        u[:, 1] = amp_a * torch.sin(2 * math.pi * 0.25 * t) + amp_b * sign
        got = float(trajectory_metrics(t, y, u, TARGET)["control_hf_share"])
        assert abs(got - expected) < 1e-9
    # one step in a 90 s flight is low-frequency (0.4 % of its power above 1 Hz)
    t_long = torch.arange(900, dtype=torch.float64) * dt
    u_long = torch.zeros(900, 3, dtype=torch.float64)
    u_long[450:, 0] = 0.3
    y_long = torch.zeros(900, 13, dtype=torch.float64)
    assert float(trajectory_metrics(t_long, y_long, u_long, TARGET)["control_hf_share"]) < 0.01
    u[:] = 0.1  # surfaces that never move: undefined
    assert math.isnan(float(trajectory_metrics(t, y, u, TARGET)["control_hf_share"]))
