"""The recovered condition's part met last, on hand-made error histories."""

import pytest
import torch

from harv_torchrl.bench.recovery_order import (
    PARTS,
    bank_capture,
    entries,
    measure,
    met_last,
    plot_aircraft,
    summarize,
)
from harv_torchrl.evaluation.metrics import recovery_index


def _errors(T: int = 12) -> torch.Tensor:
    """Two aircraft, parts (rate, alpha, beta, bank) over their tolerances (< 1 holds)."""
    e = torch.full((2, T, 4), 0.5)
    # aircraft 0: rate holds from 2, alpha from 3, beta from 1, bank from 6 (after a break at 4)
    e[0, :2, 0] = 3.0
    e[0, :3, 1] = 2.0
    e[0, :1, 2] = 1.5
    e[0, :3, 3] = 4.0
    e[0, 4:6, 3] = 1.2
    # aircraft 1 never meets the bank part
    e[1, :, 3] = 2.0
    return e


def test_entries_are_the_start_of_each_unbroken_stretch():
    e = _errors()
    k = recovery_index((e < 1).all(-1), 3)
    assert k.tolist() == [6, -1]
    got = entries(e, k)
    assert got[0].tolist() == [2, 3, 1, 6]
    assert got[1].tolist() == [-1, -1, -1, -1]
    assert PARTS[int(got[0].argmax())] == "bank"


def test_a_break_after_the_recovery_does_not_count():
    e = _errors()
    e[0, 9, 1] = 5.0  # alpha leaves its tolerance after the recovery at 6
    k = torch.tensor([6, -1])
    assert entries(e, k)[0].tolist() == [2, 3, 1, 6]


def test_ties_count_for_every_part_tied_last():
    e = torch.tensor([[2, 3, 1, 6], [4, 4, 1, 4], [-1, -1, -1, -1]])
    assert met_last(e).tolist() == [
        [False, False, False, True],
        [True, True, False, True],
        [False, False, False, False],
    ]


def test_bank_capture_runs_from_the_rates_own_entry_to_the_recovery():
    e = _errors()
    k = torch.tensor([6, -1])
    # aircraft 0: rate holds from 2; bank outside at 2, 4 and 5; recovery at 6
    assert bank_capture(e, k)[0].nonzero().flatten().tolist() == [2, 4, 5]
    e[0, 4, 0] = 1.5  # the rotation picks up again at 4: the rate's entry moves to 5
    assert entries(e, k)[0, 0] == 5
    assert bank_capture(e, k)[0].nonzero().flatten().tolist() == [5]
    # aircraft 1 never recovers: no window
    assert not bank_capture(e, k)[1].any()


def _record(T: int = 40, period: float = 0.1):
    """One aircraft: rolling (0.5 rad/s) until sample 5, banked 20 deg until 12, 100 ft lost a
    sample, on target otherwise."""
    from harv_torchrl.dynamics.state import OUTPUTS
    from harv_torchrl.evaluation.simulate import Record

    out = torch.zeros(1, T, 13)
    deg = torch.pi / 180
    out[..., OUTPUTS.index("alpha")] = 0.3
    out[..., OUTPUTS.index("V")] = 300.0
    out[0, :, OUTPUTS.index("h")] = 10_000.0 - 100.0 * torch.arange(T)
    out[0, :5, OUTPUTS.index("p")] = 0.5  # rolling until 5
    out[0, :12, OUTPUTS.index("mu")] = 20 * deg  # banked until 12
    out[0, 38, OUTPUTS.index("alpha")] = 0.0  # after the recovery and its hold: not counted
    return Record(
        t=torch.arange(T) * period,
        outputs=out,
        surfaces=torch.zeros(1, T, 3),
        load_factor=torch.ones(1, T),
        alive=torch.ones(1, T, dtype=torch.bool),
        target=torch.tensor([[0.3, 0.0, 0.0]]),
        initial=out[:, 0],
        thrust=torch.zeros(1, T),
        env_time_to_recover=torch.tensor([-1.0]),
        env_altitude_lost=torch.tensor([-1.0]),
        end_reason=torch.zeros(1, dtype=torch.int64),
    )


def test_summarize_reads_a_record():
    period = 0.1
    row = summarize(_record(period=period), period)
    assert row["recovered"] == 1
    assert abs(row["time_to_recover_p50_s"] - 1.2) < 1e-6
    assert row["altitude_lost_p50_ft"] == 1200.0
    assert row["met_last"] == {"rate": 0, "alpha": 0, "beta": 0, "bank": 1}
    assert abs(row["entry_p50_s"]["rate"] - 0.5) < 1e-6
    # samples 5..11: slow, still banked
    assert abs(row["bank_capture_s_per_aircraft"] - 0.7) < 1e-6
    assert row["bank_capture_rate_p50_rad_s"] == 0.0
    assert abs(row["bank_capture_alpha_p50_deg"] - 0.3 * 180 / torch.pi) < 1e-4
    assert abs(row["alpha_min_p50_deg"] - 0.3 * 180 / torch.pi) < 1e-4


def test_plot_aircraft_writes_a_png_of_an_aircraft_flown(tmp_path):
    rec = _record()
    flights = {"a": (rec, 0.1, [3]), "b": (rec, 0.1, [5])}
    png = plot_aircraft(flights, 3, tmp_path / "one.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.pyplot as plt

    assert not plt.get_fignums()  # closed after writing
    with pytest.raises(ValueError, match="no controller flew aircraft 4"):
        plot_aircraft(flights, 4, tmp_path / "none.png")
    assert not (tmp_path / "none.png").exists()


def test_measure_flies_every_controller_on_the_best_knowns_own_aircraft():
    table, flights = measure(["smc"], "seed", 1, 2, 3.0)
    assert list(table["rows"]) == ["smc", "best known"]
    assert table["aircraft_flown"] == [0]  # the shipped seed-spin bound is the optimiser's own
    for row in table["rows"].values():
        assert row["aircraft"] == 1
        assert row["recovered"] == 0  # 3 s into the spin
        assert row["bank_capture_s_per_aircraft"] is None
    rec, period, rows = flights["smc"]
    assert rows == [0] and rec.t.numel() == round(3.0 / period) + 1
