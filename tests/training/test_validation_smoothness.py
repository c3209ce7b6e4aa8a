"""``eval.validation.smoothness``: the validation score that chooses ``best_policy.pt`` prices
the surfaces' total variation over whole flights."""

from __future__ import annotations

import math

import pytest
from hydra import compose, initialize_config_dir

from harv_torchrl import CONF_DIR
from harv_torchrl.checks import ConfigError
from harv_torchrl.training.periodic_eval import altitude_score, eval_score, smoothness_penalty
from harv_torchrl.training.trainer import Trainer

from .conftest import TINY


def _cfg(extra=()):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=[*TINY, "logger=none", *extra])


def test_penalty_against_hand_computed_values():
    assert smoothness_penalty(20.0, 0.25, 10.0) == pytest.approx(0.25 * math.log(2.0))
    assert smoothness_penalty(90.0, 1.0, 9.0) == pytest.approx(math.log(10.0))
    assert smoothness_penalty(9.99, 1.0, 10.0) == 0.0  # within the allowance: free
    assert smoothness_penalty(500.0, 0.0, 10.0) == 0.0  # off
    assert smoothness_penalty(float("nan"), 0.25, 10.0) == math.inf  # never kept over a number


def test_the_altitude_score_against_hand_computed_values():
    """Minus the mean ln median of the groups; a median climb (or no loss at all) scores as the
    1-ft floor, where ln is undefined (a validation whose group median climbed once crashed a
    run with a math domain error); a group with no recovery scores -inf."""
    assert altitude_score([500.0, 3000.0]) == pytest.approx(-(math.log(500) + math.log(3000)) / 2)
    assert altitude_score([-20.0, 100.0]) == pytest.approx(-math.log(100) / 2)
    assert altitude_score([0.0, 100.0]) == altitude_score([0.5, 100.0])
    assert altitude_score([-20.0, 100.0]) > altitude_score([50.0, 100.0])
    assert altitude_score([None, 100.0]) == -math.inf
    assert altitude_score([float("nan")]) == -math.inf


def test_a_smoother_policy_is_kept_over_a_jerkier_one_that_loses_a_little_less():
    """Two validations of the same success rate: 500 vs 520 ft at the median of both groups,
    60 vs 12 rad of total variation. Unpriced the jerky one wins; at weight 0.25 (allowance
    10 rad) its 0.25 ln 6 = 0.45 penalty outweighs its 4 % altitude."""

    def validation(alt_ft, tv, weight):
        altitude_score = -math.log(alt_ft)
        score = altitude_score - smoothness_penalty(tv, weight, 10.0)
        return {"validation_success_rate": 1.0, "validation_score": score}

    for weight, jerky_wins in ((0.0, True), (0.25, False)):
        jerky, smooth = validation(500.0, 60.0, weight), validation(520.0, 12.0, weight)
        assert (eval_score(jerky) > eval_score(smooth)) is jerky_wins


def test_the_trainer_validation_reports_and_subtracts_the_penalty(tmp_path, monkeypatch):
    """A tiny run's policy validated unpriced and priced (allowance 0.01 rad, so any surface
    motion costs): the same altitude score and total variation, and the priced score is that
    less weight * ln(TV p90 / allowance)."""
    import harv_torchrl.training.periodic_eval as periodic_eval

    trainer = Trainer(_cfg(["algo.total_frames=64", "eval.validation.tv_allowance=0.01"]), tmp_path)
    trainer.fit()
    out, early_stop = {}, {}
    real = periodic_eval.simulate

    def spy(*args, **kwargs):
        early_stop[weight] = kwargs["stop_when_settled"]
        return real(*args, **kwargs)

    monkeypatch.setattr(periodic_eval, "simulate", spy)
    for weight in (0.0, 0.5):
        trainer.cfg.eval.validation.smoothness = weight
        out[weight] = trainer.evals.validation()
    # priced, every flight lasts the whole time (chatter after a recovery counts)
    assert early_stop == {0.0: True, 0.5: False}
    plain, priced = out[0.0], out[0.5]
    tv = priced["total_variation_p90_rad"]
    assert tv > 0.01 and tv == pytest.approx(plain["total_variation_p90_rad"])
    assert plain["smoothness_penalty"] == 0.0 and plain["score"] == plain["altitude_score"]
    assert priced["altitude_score"] == pytest.approx(plain["altitude_score"])
    assert priced["smoothness_penalty"] == pytest.approx(0.5 * math.log(tv / 0.01))
    assert priced["score"] == pytest.approx(priced["altitude_score"] - priced["smoothness_penalty"])


@pytest.mark.parametrize(
    "override, needle",
    [
        ("eval.validation.smoothness=-1", "eval.validation.smoothness"),
        ("eval.validation.tv_allowance=0", "eval.validation.tv_allowance"),
    ],
)
def test_bad_values_are_config_errors_naming_the_key(override, needle, tmp_path):
    with pytest.raises(ConfigError, match=needle):
        Trainer(_cfg([override]), tmp_path)
