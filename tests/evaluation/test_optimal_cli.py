"""``harv optimal`` end to end on a states file: it bounds the aircraft no worse than its warm
start, writes and registers the bound, and ``harv evaluate`` then prints ``x best known``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from harv_torchrl.cli import main as harv
from harv_torchrl.evaluation.bounds import bound_key, bound_path, load_bound, ratio
from harv_torchrl.evaluation.optimal import OpenLoop
from harv_torchrl.evaluation.scenarios import states_env
from harv_torchrl.evaluation.simulate import simulate

ROOT = Path(__file__).resolve().parents[2]
GENERALIST = ROOT / "docs" / "policies" / "generalist"
# A mildly rotating, banked, descending aircraft (wind-axis row, evaluate's file format)
ROW = "280.0,0.4,0.03,0.3,0.05,0.2,0.3,-0.3,8000.0"


@pytest.fixture
def states_file(tmp_path, monkeypatch):
    monkeypatch.setenv("HARV_CACHE_DIR", str(tmp_path / "cache"))
    path = tmp_path / "one.csv"
    path.write_text("V,alpha,beta,p,q,r,mu,gamma,h\n" + ROW + "\n")
    return path


def test_optimal_bounds_a_states_file_and_evaluate_prints_the_ratio(states_file, tmp_path, capsys):
    out = tmp_path / "opt"
    rc = harv(
        [
            "optimal",
            "--initial-states",
            str(states_file),
            "--warm-start",
            f"rl={GENERALIST}",
            "--iterations",
            "6",
            "--verify-every",
            "3",
            "--fractions",
            "1.0",
            "--seconds",
            "5",
            "--no-compile",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "aircraft 0: best known" in text
    bound = torch.load(out / "bound.pt", weights_only=True)
    warm = bound["warm_starts"]["rl"]
    assert bool(bound["recovered"][0]) and bool(warm["recovered"][0])
    # never worse than the warm start's own flight (that flight is a known recovery)
    assert float(bound["altitude_lost_ft"][0]) <= float(warm["altitude_lost_ft"][0])
    summary = json.loads((out / "optimal.json").read_text())
    assert summary["n"] == 1 and summary["key"] == bound["key"]
    # the convergence: re-flown at iterations 3 and 6, from the warm start's flight at 0, never
    # rising, and ending at the bound
    conv = bound["convergence"]
    assert conv["iteration"].tolist() == [0, 3, 6]
    lost = conv["altitude_lost_ft"][:, 0]
    assert float(lost[0]) == pytest.approx(float(warm["altitude_lost_ft"][0]))
    assert bool((lost[1:] <= lost[:-1]).all())
    assert float(lost[-1]) == float(bound["altitude_lost_ft"][0])
    assert summary["convergence"]["iteration"] == [0, 3, 6]
    # the stored commands are the best known's history, whichever source it came from (the
    # warm start's applied surfaces when its own flight stayed best): re-flown, the same loss
    env = states_env(bound["states"].float(), seconds=5.0, control_period=0.1)
    again = simulate(env, OpenLoop(bound["commands"].float(), 0.1)).metrics()
    assert bool(again["recovered"][0]), bound["source"]
    assert float(again["altitude_lost_ft"][0]) == pytest.approx(
        float(bound["altitude_lost_ft"][0]), rel=1e-4
    )
    assert (out / "convergence.png").stat().st_size > 0
    # registered in the cache under the states' hash, where evaluate looks
    cached = bound_path(bound["states"])
    assert cached is not None and cached.is_file()
    assert load_bound(bound["states"]) is not None
    assert load_bound(bound["states"] + 1.0) is None  # other aircraft: no bound

    rc = harv(
        [
            "evaluate",
            "--controllers",
            f"rl={GENERALIST}",
            "--initial-states",
            str(states_file),
            "--seconds",
            "5",
            "--no-progress",
            "--out",
            str(tmp_path / "ev"),
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "x best known" in text
    report = json.loads((tmp_path / "ev" / "states.json").read_text())
    x = report["controllers"]["rl"]["x_best_known"]["p50"]
    assert x == pytest.approx(
        float(warm["altitude_lost_ft"][0]) / float(bound["altitude_lost_ft"][0]), rel=1e-6
    )
    assert x >= 1.0


def test_open_loop_replays_rows_and_holds_the_last_command():
    cmds = torch.arange(12, dtype=torch.float64).reshape(2, 2, 3)
    ol = OpenLoop(cmds, 0.1)
    from tensordict import TensorDict

    td = TensorDict(
        {"time": torch.tensor([[0.0], [0.1]]), "plant_state": torch.zeros(2, 13)}, batch_size=[2]
    )
    assert ol(td)["action"].tolist() == [[0, 1, 2], [9, 10, 11]]
    td["time"] = torch.tensor([[5.0], [5.0]])
    assert ol(td)["action"].tolist() == [[3, 4, 5], [9, 10, 11]]


def test_bound_key_and_ratio():
    s = torch.randn(3, 13, dtype=torch.float64)
    assert bound_key(s) == bound_key(s.float().double()) and bound_key(s) != bound_key(s * 2)
    r = ratio(torch.tensor([200.0, float("nan"), 300.0]), torch.tensor([100.0, 50.0, 0.0]))
    assert r[0] == 2.0 and r[1].isnan() and r[2].isnan()


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--fractions", "1.5"], "fractions must be in (0, 1]"),
        (["--fractions", "a,b"], "--fractions 'a,b' is not"),
        (["--scenario", "nope"], "--scenario 'nope': choose one of"),
        (["--iterations", "-1"], "--iterations must be >= 0"),
        (["--verify-every", "0"], "--verify-every must be >= 1"),
        (["--warm-start", "lqr"], "unknown controller 'lqr'"),
    ],
)
def test_bad_options_are_one_line_errors(argv, needle, capsys, tmp_path):
    rc = harv(["optimal", *argv, "--out", str(tmp_path), "--no-compile"])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1
