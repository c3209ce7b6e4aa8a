"""``scripts/teacher_screen.py``: controllers with their options flown on draws of their own."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest
import torch

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "teacher_screen.py"
spec = importlib.util.spec_from_file_location("teacher_screen", SCRIPT)
screen = importlib.util.module_from_spec(spec)
spec.loader.exec_module(screen)


def test_a_spec_is_a_name_and_its_json_keywords():
    assert screen.parse_spec("smc") == ("smc", {})
    assert screen.parse_spec('pare_smc:{"smc": {"spin_rate": 1.6}}') == (
        "pare_smc",
        {"smc": {"spin_rate": 1.6}},
    )
    with pytest.raises(SystemExit, match=r"'smc:\{spin_rate\}'.*not JSON"):
        screen.parse_spec("smc:{spin_rate}")
    with pytest.raises(SystemExit, match=r"must be a JSON object, got \[1\]"):
        screen.parse_spec("smc:[1]")


def test_the_draws_are_the_departure_bank_of_the_seed():
    from harv_torchrl.envs.departures import DepartureDistribution, departure_bank

    x, u = screen.draws(2, 0, seed=screen.SEED)
    assert x.shape == (2, 13) and u.shape == (2, 3)
    mine, held = departure_bank(2, DepartureDistribution(), seed=screen.SEED, dtype=torch.float32)
    assert torch.equal(x, mine) and torch.equal(u, held[:, :3])  # (the bank, cached)


def test_a_bad_controller_option_names_the_spec(capsys):
    with pytest.raises(SystemExit, match=r"'smc:\{\"no_such_gain\": 1\}'"):
        screen.main(['smc:{"no_such_gain": 1}', "--departures", "1", "--spins", "0"])


def test_an_output_path_that_is_a_link_is_refused_before_any_flight(tmp_path):
    (tmp_path / "elsewhere.json").write_text("keep")
    (tmp_path / "out.json").symlink_to(tmp_path / "elsewhere.json")
    with pytest.raises(SystemExit, match="link"):
        screen.main(["smc", "--out", str(tmp_path / "out.json")])
    assert (tmp_path / "elsewhere.json").read_text() == "keep"


def test_a_short_screen_writes_each_group_per_controller(tmp_path):
    out = tmp_path / "screen.json"
    short = ["--seconds", "2", "--out", str(out)]
    pare = ["pare", 'pare:{"k_ail": 1.0}']
    assert screen.main([*pare, "--departures", "2", "--spins", "0", *short]) == 0  # bank above
    data = json.loads(out.read_text())
    assert data["settings"]["seed"] == screen.SEED and data["settings"]["seconds"] == 2.0
    assert [r["controller"] for r in data["rows"]] == pare
    for row in data["rows"]:
        assert set(row) & {"departures", "spins"} == {"departures"}
        assert 0.0 <= row["departures"]["recovered"] <= 1.0
    assert screen.main(["pare", "--departures", "0", "--spins", "1", *short]) == 0
    (row,) = json.loads(out.read_text())["rows"]
    assert "departures" not in row and 0.0 <= row["spins"]["recovered"] <= 1.0
