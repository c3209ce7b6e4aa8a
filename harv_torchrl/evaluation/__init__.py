"""The recovery benchmark: metrics, closed-loop simulation, the paper's figures, Monte-Carlo and
robustness studies, and the ``harv evaluate`` report (:func:`run_evaluation`)."""

from __future__ import annotations

from .metrics import METRIC_KEYS, normal_load_factor, recovered_condition, trajectory_metrics
from .report import run_evaluation
from .scenarios import EVAL_UPSETS, ROBUST_SPREAD, scenario_states, seed_env, states_env
from .simulate import Record, simulate
from .tables import summarize_batch

__all__ = [
    "EVAL_UPSETS",
    "METRIC_KEYS",
    "ROBUST_SPREAD",
    "Record",
    "normal_load_factor",
    "recovered_condition",
    "run_evaluation",
    "seed_env",
    "simulate",
    "scenario_states",
    "states_env",
    "summarize_batch",
    "trajectory_metrics",
]
