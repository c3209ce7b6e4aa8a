"""``harv finetune`` (:mod:`harv_torchrl.training.finetune`) on a shipped policy, small: the
policy it writes loads as a controller, a step is kept only where the env's latch says every
recovery held and the median altitude fell, on its handovers and on others, and (opt-in, ``-m
slow``) the same seed gives the same weights."""

from __future__ import annotations

import json
import math
import shutil

import pytest
import torch

from harv_torchrl.cli import main as harv
from harv_torchrl.controllers import make_controller
from harv_torchrl.policies.checkpoint import load
from harv_torchrl.training.finetune import finetune

from .conftest import ROOT

POLICY = ROOT / "docs" / "policies" / "smooth" / "seed0"
#: departures (they recover within seconds) from the suite's small banks
SMALL = {"bank_size": 2, "departure_bank_size": 16, "reset_mode": "departure"}


def _run(out):
    # one RK4 step a control period: the mechanics, at a fifth of the default's flights
    return finetune(
        POLICY,
        out,
        steps=1,
        aircraft=8,
        seconds=10.0,
        dt=0.1,
        env_overrides=SMALL,
        validation={"n": 8, "spins": 0, "seconds": 10},  # departures recover within 10 s
        log=lambda s: None,
    )


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    out = tmp_path_factory.mktemp("finetune") / "a"
    return out, _run(out)


def test_a_step_is_kept_only_where_the_latch_improves(first):
    tmp, hist = first
    (entry,) = hist
    assert entry["recovered"] >= 1 and entry["tried"]  # a finite gradient, three sizes tried
    for share, tried in entry["tried"].items():
        assert set(tried) == {"lost", "ratio_p50", "recovered"}
        if float(share) == entry["kept"]:
            assert tried["lost"] == 0 and tried["ratio_p50"] < 1.0
    better = [t for t in entry["tried"].values() if t["lost"] == 0 and t["ratio_p50"] < 1.0]
    if entry["kept"]:  # the best of the sizes, confirmed on other handovers
        assert entry["ratio_p50"] == min(t["ratio_p50"] for t in better)
        assert entry["confirm"]["lost"] == 0 and entry["confirm"]["ratio_p50"] < 1.0
    elif better:  # a size passed on its own handovers: the others refused it
        assert entry["confirm"]["lost"] > 0 or entry["confirm"]["ratio_p50"] >= 1.0
    else:
        assert "confirm" not in entry
    written = json.loads((tmp / "finetune.json").read_text())
    assert written["steps"][0]["kept"] == entry["kept"] and written["aircraft"] == 8
    # the source run's validation split scored the start; a step it flew was kept only if
    # it recovered no fewer and scored no lower there
    start = written["validation"]["source"]
    assert 0.0 <= start["success_rate"] <= 1.0 and math.isfinite(start["score"])
    confirmed = "confirm" in entry and not entry["confirm"]["lost"]
    confirmed = confirmed and entry["confirm"]["ratio_p50"] < 1.0
    assert ("validation" in entry) == confirmed  # it flies every confirmed step, only those
    if "validation" in entry:
        then = (entry["validation"]["success_rate"], entry["validation"]["score"])
        assert (then >= (start["success_rate"], start["score"])) == (entry["kept"] > 0)
    elif entry["kept"]:
        pytest.fail("a step was kept without the validation split flying it")
    # the file is a policy file of the same net, and a controller flies it
    new, old = load(tmp / "policy.pt"), load(POLICY / "policy.pt")
    assert new["kind"] == "policy" and new["net_cfg"] == old["net_cfg"]
    same = all(torch.equal(new["actor"][k], old["actor"][k]) for k in old["actor"])
    assert same == (entry["kept"] == 0)
    assert make_controller(f"rl={tmp}").info["file"].endswith("policy.pt")


@pytest.mark.slow
def test_the_same_seed_gives_the_same_step(first, tmp_path):
    """Deterministic for a seed: the same handovers, gradient, choice and weights."""
    tmp, (entry,) = first
    again = _run(tmp_path / "b")
    assert again[0]["grad_norm"] == entry["grad_norm"] and again[0]["kept"] == entry["kept"]
    new, twin = load(tmp / "policy.pt"), load(tmp_path / "b" / "policy.pt")
    assert all(torch.equal(twin["actor"][k], new["actor"][k]) for k in new["actor"])


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--steps", "0"], "steps must be in [1, 5000]"),
        (["--aircraft", "5000"], "aircraft in [1, 4096]"),
        (["--window", "-1"], "window >= 0"),
        (["--seed", "-1"], "seed must be in [0, 9999], got -1"),
        (["--dt", "0.03"], "dt=0.03 must divide the policy's control period, 0.1 s"),
    ],
)
def test_bad_arguments_are_one_line_before_any_work(tmp_path, capsys, argv, needle):
    code = harv(["finetune", str(POLICY), "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_a_bare_policy_file_has_no_validation_split_unless_told(tmp_path, capsys):
    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(POLICY / "policy.pt", bare / "policy.pt")
    code = harv(["finetune", str(bare / "policy.pt"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "no config.yaml beside the policy" in err and "--no-validate" in err
    assert not (tmp_path / "o").exists()
    hist = finetune(
        bare / "policy.pt",
        tmp_path / "o",
        steps=1,
        aircraft=4,
        seconds=5.0,
        dt=0.1,
        validate=False,
        env_overrides=SMALL,
        log=lambda s: None,
    )
    assert len(hist) == 1 and "validation" not in hist[0]
    assert json.loads((tmp_path / "o" / "finetune.json").read_text())["validation"] is None


def test_the_surface_variation_counts_each_aircraft_from_its_cut_to_its_own_knot():
    from harv_torchrl.training.finetune import surface_variation

    # two aircraft, four samples (0: the reset's, as fly lists them) of the three surfaces:
    # the first moves 0.1 rad on one surface each step, the second chatters +/-0.2 rad on two
    a = [
        torch.tensor([[0.1 * k, 0.0, 0.0], [0.2 * (k % 2), -0.2 * (k % 2), 0.5]]) for k in range(4)
    ]
    # up to sample 3: the first's 3 steps of 0.1; up to sample 2: the second's 2 of 0.4
    assert surface_variation(a, torch.tensor([3, 2])).tolist() == pytest.approx([0.3, 0.8])
    # from a cut at sample 1 (the first) and 0 (the second)
    tv = surface_variation(a, torch.tensor([3, 2]), torch.tensor([1, 0]))
    assert tv.tolist() == pytest.approx([0.2, 0.8])
    assert surface_variation(a, torch.tensor([0, 0])).tolist() == [0.0, 0.0]


def test_a_run_without_a_validation_split_is_told_so(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(POLICY / "policy.pt", run / "policy.pt")
    text = (POLICY / "config.yaml").read_text()
    (run / "config.yaml").write_text(text.replace("\neval:", "\nold_eval:", 1))
    code = harv(["finetune", str(run), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "has no validation split" in err and "--no-validate" in err
    assert not (tmp_path / "o").exists()
