"""``--initial-states FILE``: the three formats round-trip, bad files are one line naming the bad
column or row, and ``harv evaluate`` flies exactly those states."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from harv_torchrl.cli import main as harv
from harv_torchrl.evaluation.scenarios import (
    STATE_COLUMNS,
    load_initial_states,
    save_initial_states,
    scenario_states,
)

ROW = "250.0,1.2,0.03,-0.6,0.18,-1.46,-1.35,-1.5,8000.0"


@pytest.fixture(scope="module")
def states():
    return scenario_states("box", 6, seed=5)[0]


@pytest.mark.parametrize("suffix", [".csv", ".npy", ".pt"])
def test_each_format_round_trips(states, tmp_path, suffix):
    path = save_initial_states(states, tmp_path / f"s{suffix}")
    back = load_initial_states(path)
    assert back.shape == (6, 13)
    # body velocities, rates, attitude and altitude are recovered (heading is set to 0)
    assert torch.allclose(back[:, :10], states[:, :10], atol=1e-9)
    assert torch.allclose(back[:, 12], states[:, 12])


@pytest.mark.parametrize(
    "content, match",
    [
        ("V,alpha,beta\n" + ROW, r"header \['V', 'alpha', 'beta'\] is not"),
        (ROW + ",1.0", "row 0 has 10 columns, expected 9"),
        (ROW + "\n" + ROW.replace("1.2", "x"), "row 1 has a cell that is not a number"),
        (ROW.replace("250.0", "nan"), "row 0 column V is nan, not finite"),
        (ROW.replace("1.2,", "1.7,"), r"row 0 column alpha = 1.7 is outside \[-0.244346, 1.5708\]"),
        (ROW.replace("250.0", "20.0"), r"row 0 column V = 20 is outside \[60, 1500\]"),
        (ROW.replace("8000.0", "-5.0"), r"row 0 column h = -5 is outside"),
    ],
)
def test_bad_csv_files_name_the_bad_row_or_column(tmp_path, content, match):
    path = tmp_path / "bad.csv"
    path.write_text(content + "\n")
    with pytest.raises(ValueError, match=match):
        load_initial_states(path)


def test_bad_files_of_other_kinds(tmp_path):
    np.save(tmp_path / "s.npy", np.zeros((3, 8)))
    with pytest.raises(ValueError, match=r"shape \(3, 8\), expected"):
        load_initial_states(tmp_path / "s.npy")
    (tmp_path / "s.txt").write_text(ROW)
    with pytest.raises(ValueError, match="unknown format '.txt'"):
        load_initial_states(tmp_path / "s.txt")
    with pytest.raises(ValueError, match="does not exist"):
        load_initial_states(tmp_path / "none.csv")
    torch.save({"a": 1}, tmp_path / "d.pt")
    with pytest.raises(ValueError, match="holds a dict, not a tensor"):
        load_initial_states(tmp_path / "d.pt")


def test_harv_evaluate_flies_the_file_and_a_bad_file_is_one_line(states, tmp_path, capsys):
    path = save_initial_states(states[:3], tmp_path / "mine.csv")
    out = tmp_path / "report"
    rc = harv(
        [
            "evaluate",
            "--controllers",
            "smc,neutral",
            "--initial-states",
            str(path),
            "--out",
            str(out),
            "--seconds",
            "1",
            "--no-progress",
        ]
    )
    assert rc == 0, capsys.readouterr().err
    meta = json.loads((out / "states.json").read_text())
    assert meta["n"] == 3 and meta["initial_states"] == str(path)
    for s in meta["controllers"].values():
        assert s["recovered"] + sum(s["failures"].values()) == 3
    assert not (out / "metrics.json").exists()  # no --scenario: the file alone
    bad = tmp_path / "bad.csv"
    bad.write_text(",".join(STATE_COLUMNS) + "\n" + ROW.replace("8000.0", "inf") + "\n")
    capsys.readouterr()
    rc = harv(
        [
            "evaluate",
            "--controllers",
            "smc",
            "--initial-states",
            str(bad),
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("harv: error: --initial-states") and "column h" in err
    assert err.strip().count("\n") == 0


def test_unknown_scenario_is_one_line(capsys, tmp_path):
    rc = harv(["evaluate", "--scenario", "seed,spinz", "--out", str(tmp_path), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "spinz" in err and "departures, spins, box" in err
