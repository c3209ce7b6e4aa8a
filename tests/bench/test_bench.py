"""The benchmark harness: real cells in fresh processes, the report's arithmetic, bad input.

Speeds are measured by ``python -m harv_torchrl.bench``, never asserted here; these tests check
that a cell measures the real env and that the report derives its ratios from what was measured.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from harv_torchrl.bench import report
from harv_torchrl.bench.common import run_cell


def test_env_cell_runs_the_real_env_in_a_fresh_process_and_reports_memory():
    spec = dict(
        threads=1, device="cpu", seconds=0.05, control_period=0.1, gamma=0.995, n=3, compiled=False
    )
    row = run_cell("env", spec)
    assert row["kind"] == "env" and row["n"] == 3 and row["mode"] == "eager"
    # N aircraft per call: the aircraft rate is N times the call rate
    assert row["steps_per_s"] == pytest.approx(3 * 1e3 / row["step_ms"], rel=1e-6)
    # the plant alone (the same substeps) is measured beside the step; which is faster is the
    # benchmark's report, not a test's (a busy machine can reverse a 0.05 s timing)
    assert row["plant_steps_per_s"] > 0 and row["steps_per_s"] > 0
    assert row["peak_rss_mb"] > 50  # torch alone is more than this


def test_gym_cell_steps_the_registered_twin():
    row = run_cell(
        "gym", dict(threads=1, device="cpu", seconds=0.05, control_period=0.1, gamma=0.995)
    )
    assert row["kind"] == "gym" and row["n"] == 1 and row["steps_per_s"] > 0


def test_numpy_cell_steps_the_numpy_baseline():
    row = run_cell(
        "numpy", dict(threads=1, device="cpu", seconds=0.05, control_period=0.1, gamma=0.995)
    )
    assert row["kind"] == "numpy" and row["n"] == 1 and row["steps_per_s"] > 0


def _rows():
    return [
        dict(
            kind="numpy",
            n=1,
            mode="NumPy baseline",
            steps_per_s=800.0,
            step_ms=1.25,
            first_step_s=None,
            peak_rss_mb=250.0,
        ),
        dict(
            kind="gym",
            n=1,
            mode="gym twin",
            steps_per_s=20.0,
            step_ms=50.0,
            first_step_s=None,
            peak_rss_mb=300.0,
        ),
        dict(
            kind="env",
            n=4096,
            mode="compile",
            steps_per_s=40_000.0,
            plant_steps_per_s=50_000.0,
            step_ms=102.4,
            first_step_s=41.0,
            peak_rss_mb=900.0,
        ),
    ]


def test_env_table_ratios_are_against_the_numpy_and_gym_twin_rows():
    lines = report.render_env(_rows(), markdown=True)
    assert lines[0].startswith(
        "| N | env | aircraft steps/s | vs NumPy | vs gym twin | plant alone | env / plant |"
    )
    assert "| 4096 | compile | 40.00k | 50x | 2,000x | 50.00k | 80 % |" in lines[-1]
    assert "| 1 | gym twin | 20.0 | 0.03x | 1.00x |" in lines[-2]


def test_ppo_report_ratio_profile_and_extrapolation_come_from_the_measured_cells():
    ours = dict(
        num_envs=1024,
        fps=9000.0,
        frames_per_batch=32768,
        collect_s=2.0,
        update_s=1.5,
        first_iteration_s=60.0,
        peak_rss_mb=1500.0,
    )
    sb3 = dict(
        num_envs=1,
        fps=15.0,
        frames_per_batch=2048,
        collect_s=130.0,
        update_s=5.0,
        first_iteration_s=None,
        peak_rss_mb=400.0,
    )
    profile = dict(
        n=1024, substeps=10, plant_ms=40.0, policy_ms=5.0, env_step_ms=50.0, steps_per_batch=32
    )
    ppo = dict(
        ours=ours,
        sb3=sb3,
        profile=profile,
        first_ours=dict(recovered=True, wall_s=300.0, frames=1_800_000),
        first_sb3=dict(
            recovered=False, wall_s=870.0, frames=12_288, timed_out=True, budget_s=900.0
        ),
    )
    text = "\n".join(report.render_ppo(ppo, markdown=False))
    assert "600x" in text  # 9000 / 15
    assert "300 s (1.80M frames)" in text
    assert "not reached: budget of 900 s ran out (12.29k frames by 870 s)" in text
    # 32 steps: plant 1.28 s, rest of the env step 0.32 s, policy 0.16 s, the rest of 2.0 s
    assert "plant 1.28 s" in text and "rest of the env step 0.32 s" in text
    assert "policy 0.16 s, collector overhead 0.24 s" in text
    assert "33.3 h" in text  # 1.8M frames at 15 frames/s


def test_report_reprints_a_saved_result(tmp_path):
    import json

    saved = tmp_path / "bench.json"
    saved.write_text(
        json.dumps(
            dict(
                machine=dict(
                    cpu="x", cores=2, threads=1, device="cpu", torch="2", python="3", load_1min=0.1
                ),
                control_period=0.1,
                env=_rows(),
                total_s=1.0,
            )
        )
    )
    proc = subprocess.run(
        [sys.executable, "-m", "harv_torchrl.bench", "report", str(saved), "--markdown"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert "| 4096 | compile | 40.00k | 50x | 2,000x |" in proc.stdout


def test_plot_writes_a_png(tmp_path):
    out = tmp_path / "fig" / "steps.png"
    report.plot(_rows(), out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["env", "--sizes", "0,64"], "'0,64': sizes must be integers >= 1"),
        (["env", "--sizes", "a"], "'a' is not a comma list of integers"),
        (["env", "--threads", "0"], "--threads must be >= 1, got 0"),
    ],
)
def test_bad_arguments_exit_non_zero_naming_the_value(argv, message):
    proc = subprocess.run(
        [sys.executable, "-m", "harv_torchrl.bench", *argv], capture_output=True, text=True
    )
    assert proc.returncode != 0
    assert message in proc.stderr


def test_ppo_report_adds_the_numpy_baseline_row_and_its_ratio():
    ours = dict(
        num_envs=1024,
        fps=9000.0,
        frames_per_batch=32768,
        collect_s=2.0,
        update_s=1.5,
        first_iteration_s=60.0,
        peak_rss_mb=1500.0,
    )
    sb3 = dict(
        num_envs=1,
        fps=15.0,
        frames_per_batch=2048,
        collect_s=130.0,
        update_s=5.0,
        first_iteration_s=None,
        peak_rss_mb=400.0,
    )
    base = dict(sb3, fps=500.0, collect_s=4.0)
    text = "\n".join(report.render_ppo(dict(ours=ours, sb3=sb3, sb3_numpy=base), markdown=True))
    assert "| train.py (TorchRL) | 1,024 | 9,000 | 600x | 18x |" in text
    assert "| SB3 PPO + NumPy env | 1 | 500 | 33x | 1.00x |" in text


def test_the_sb3_twin_trains_on_the_task_of_the_composed_configuration():
    """Both PPO pipelines train on one task: the SB3 twin has the env options of the composed
    ``cfg.env`` (``env=spin``'s ground rule, failure penalty, episode length, handover draw),
    flies the fast path, and its per-step rewards over a flight equal those of ``train.py``'s
    env (``make_env``) on the same seeded task (the paper's weights, which
    ``reward_transforms("pbrs")`` keeps, would differ)."""
    import dataclasses

    import torch

    from harv_torchrl.bench.ppo import compose, sb3_twin
    from harv_torchrl.training.builders import make_env

    cfg = compose([])
    twin = sb3_twin(cfg)
    assert twin.unwrapped.fast
    ref = make_env(
        cfg.env,
        cfg.reward,
        gamma=float(cfg.algo.gamma),
        num_envs=1,
        compile_plant=False,
        stagger_start=False,
        normalize=False,
    )
    mine_opts = dataclasses.asdict(ref.base_env.options)
    twin_opts = dataclasses.asdict(twin.unwrapped._env.base_env.options)
    assert twin_opts == mine_opts
    assert twin_opts["ground"] == "truncate_recovered"  # env=spin's, not the env's default
    ref.set_seed(3)
    td = ref.reset()
    twin.reset(seed=3)
    action = torch.tensor([[-0.2, 0.3, -0.4]])  # stabilator, aileron, rudder (rad)
    mine, theirs = [], []
    for _ in range(15):
        _, r, term, trunc, _ = twin.step(action[0].numpy())
        out, td = ref.step_and_maybe_reset(td.set("action", action))
        mine.append(float(out["next", "reward"]))
        theirs.append(float(r))
        assert not (term or trunc)
    assert theirs == pytest.approx(mine, rel=1e-4)  # float64 fast path, float32 env
    # the composed reward is not the paper's: its altitude cost alone is far past the tolerance
    assert float(out["next", "reward_parts", "altitude"].abs().sum()) > 0.1
