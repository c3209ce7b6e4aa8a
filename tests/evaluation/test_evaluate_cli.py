"""``harv evaluate`` end to end on a small set writes every promised file; bad controller specs
and checkpoint paths are one-line errors."""

from __future__ import annotations

import json

import pytest

from harv_torchrl.cli import main
from harv_torchrl.envs.initial_conditions import UpsetDistribution
from harv_torchrl.evaluation import EVAL_UPSETS
from harv_torchrl.evaluation.scenarios import disjoint_from_training

REQUIRED = (
    "recovered",
    "time_to_recover_s",
    "altitude_lost_ft",
    "min_altitude_ft",
    "peak_rate_rad_s",
    "peak_load_factor_g",
    "control_effort",
    "control_total_variation",
)
FILES = (
    "index.md",
    "metrics.md",
    "metrics.csv",
    "metrics.json",
    "fig3_V_alpha_beta.png",
    "fig4_p_q_r.png",
    "fig5_mu_gamma_h.png",
    "fig6_de_da_dr.png",
    "twelve_panel.png",
    "monte_carlo.md",
    "monte_carlo.json",
    "success_map.png",
    "robustness.md",
    "robustness.json",
    "success_map_robust.png",
)


def test_evaluate_writes_every_promised_file(tmp_path, tiny_policy_dir, capsys):
    out = tmp_path / "report"
    rc = main(
        [
            "evaluate",
            "--controllers",
            f"smc,pare,neutral,rl={tiny_policy_dir}",
            "--out",
            str(out),
            "--seconds",
            "2",
            "--monte-carlo",
            "16",
            "--mc-seconds",
            "1",
            "--robustness",
            "--seed",
            "1",
            "--no-progress",
        ]
    )
    assert rc == 0, capsys.readouterr().err
    for name in FILES:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {"smc", "pare", "neutral", "rl"}
    for row in metrics.values():
        assert set(REQUIRED) <= set(row)
    mc = json.loads((out / "monte_carlo.json").read_text())
    assert mc["n"] == 16 and set(mc["controllers"]) == {"smc", "pare", "neutral", "rl"}
    for s in mc["controllers"].values():  # every aircraft is recovered or failed one way
        assert s["recovered"] + sum(s["failures"].values()) == 16
        assert {"ground", "alpha_envelope", "not_recovered_in_time"} <= set(s["failures"])
    assert json.loads((out / "robustness.json").read_text())["actuator"] == "rate_limited"
    index = (out / "index.md").read_text()
    for png in (
        "fig3_V_alpha_beta.png",
        "fig6_de_da_dr.png",
        "success_map.png",
        "success_map_robust.png",
    ):
        assert f"]({png})" in index
    assert "| smc |" in index


@pytest.mark.parametrize(
    "spec, needle", [("smc,lqr", "unknown controller 'lqr'"), ("rl={missing}", "does not exist")]
)
def test_bad_controller_is_a_one_line_error(spec, needle, tmp_path, capsys):
    spec = spec.format(missing=tmp_path / "nope" / "policy.pt")
    rc = main(["evaluate", "--controllers", spec, "--out", str(tmp_path / "r"), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and err.count("\n") == 1
    assert not (tmp_path / "r").exists()  # failed before flying or writing anything


def test_evaluation_upsets_are_disjoint_from_training():
    assert disjoint_from_training(EVAL_UPSETS)
    train = UpsetDistribution()
    assert not disjoint_from_training(train, train)
    assert EVAL_UPSETS.h[0] >= train.h[1]  # the held-out coordinate: altitude above training


def test_the_generator_seeds_of_every_set_lie_apart():
    """The split table's seeds (docs/evaluation.md): validation, the benchmark's departures
    and spins for any ``--seed`` below a million, the demonstrations' for any
    ``algo.demos.seed`` below a million, and every ``harv finetune`` seed's handovers and
    confirming handovers occupy ranges that do not meet."""
    from harv_torchrl.evaluation.scenarios import DEPARTURE_SEED, SPIN_SEED
    from harv_torchrl.training import finetune
    from harv_torchrl.training.demos import DEMO_SEED_OFFSET
    from harv_torchrl.training.periodic_eval import VALIDATION_SEED

    million = 1_000_000
    tuned = finetune.SEED_OFFSET + 10_000 * (finetune.MAX_SEED + 1)
    # a step's handovers and its confirming ones stay inside its seed's 10,000
    assert 2 * finetune.CONFIRM_OFFSET <= 10_000
    ranges = sorted(
        [
            ("validation", VALIDATION_SEED, VALIDATION_SEED + 1),
            ("departures", DEPARTURE_SEED, DEPARTURE_SEED + million),
            ("spins", SPIN_SEED, SPIN_SEED + million),
            ("demonstrations", DEMO_SEED_OFFSET, DEMO_SEED_OFFSET + million),
            ("fine-tuning", finetune.SEED_OFFSET, tuned),
        ],
        key=lambda r: r[1],
    )
    for (a, _, end), (b, start, _) in zip(ranges, ranges[1:]):
        assert end <= start, f"{a}'s seeds run into {b}'s"
