"""The ``harv`` command line: JSON output, figures and clear errors."""

from __future__ import annotations

import csv
import json

import pytest

from harv_torchrl.cli import main


def test_trim_level_json_is_parseable_with_residual_below_1e9(capsys):
    assert main(["trim", "level", "--speed", "600", "--altitude", "15000", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["residual"] < 1e-9
    assert set(out["state"]) == {"V", "alpha", "beta", "p", "q", "r", "mu", "gamma"}
    assert set(out["controls"]) == {"de", "da", "dr", "thrust"}
    assert out["state"]["V"] == pytest.approx(600.0)
    assert all(len(pair) == 2 for pair in out["eigenvalues"])


def test_trim_spin_json_is_parseable_with_residual_below_1e9(capsys):
    assert main(["trim", "spin", "--de", "-25", "--altitude", "15000", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["residual"] < 1e-9
    assert out["controls"]["de"] == pytest.approx(-25 * 3.141592653589793 / 180)
    assert len(out["eigenvalues"]) == 8


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["trim", "level", "--speed", "-3", "--altitude", "100"], "-3.0"),
        (["trim", "level", "--speed", "300", "--altitude", "9e9"], "9000000000.0"),
        (["simulate", "--seconds", "0"], "--seconds"),
    ],
)
def test_bad_values_exit_2_with_a_message_naming_them(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1


def test_non_finite_surface_is_rejected_by_the_parser(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["trim", "spin", "--de", "nan"])
    assert exc.value.code == 2
    assert "not a finite number" in capsys.readouterr().err


def test_simulate_writes_png_and_csv_of_the_seed_scenario(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", "--hold", "1", "--seconds", "0.5", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    png = out / "trajectory.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with (out / "trajectory.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    # 1.5 s at 0.01 s -> 151 samples; the first is s0 at 15,000 ft with pro-spin stabilator.
    assert len(rows) == 151
    assert float(rows[0]["h"]) == pytest.approx(15_000.0)
    assert float(rows[0]["de"]) == pytest.approx(-25 * 3.141592653589793 / 180)
    assert float(rows[-1]["de"]) == 0.0
    assert summary["final"]["t_s"] == pytest.approx(1.5)


def test_simulate_stops_at_the_ground_and_bounds_the_flight(tmp_path, capsys):
    from harv_torchrl.envs.seed import PRO_SPIN_SURFACES, seed_state
    from harv_torchrl.scenario import fixed, simulate

    # s0 at 250 ft: an hour is asked for, the flight ends at the first sample below ground
    seen = []
    traj = simulate(
        seed_state(altitude=250.0),
        fixed(PRO_SPIN_SURFACES),
        3_600.0,
        stop_at_ground=True,
        record_every=10,
        on_sample=lambda t, y, u: seen.append((t, float(y[12]))),
    )
    assert traj.outputs[-1, 12] < 0 <= traj.outputs[-2, 12]
    assert float(traj.t[-1]) < 5.0 and seen[-1][1] < 0 <= seen[-2][1]
    # on_sample saw every 0.01 s step, the trajectory every 10th (and the last)
    assert len(seen) == round(seen[-1][0] / 0.01) + 1 and len(traj.t) < len(seen) / 5
    assert main(["simulate", "--seconds", "1e9", "--out", str(tmp_path)]) == 2
    assert "--seconds must be in (0, 3600], got 1e+09" in capsys.readouterr().err
