"""Family D: the smaller bad inputs of ``harv``, each one line naming the value and what is
allowed, exit code 2, no traceback, before any work (and no file written)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ._harness import harv_refuses

ROW = "250.0,1.0,0.0,0.0,0.0,0.5,0.0,-1.2,15000.0"


def test_threads_zero_is_one_line(capsys):
    harv_refuses(
        ["--threads", "0", "trim", "level", "--speed", "600", "--altitude", "1"],
        capsys,
        "--threads",
        "[1, 1024]",
        "got 0",
    )


def test_harv_threads_and_train_py_threads_are_one_rule(capsys):
    """``harv --threads`` and ``train.py threads=`` refuse the same values with the same range
    (``checks.THREADS``) and accept its top."""
    from hydra import compose, initialize_config_dir

    from harv_torchrl import CONF_DIR
    from harv_torchrl.checks import THREADS
    from harv_torchrl.training.schema import validate_config

    top = int(THREADS.hi)
    harv_refuses(
        ["--threads", str(top + 1), "trim", "level", "--speed", "600", "--altitude", "1"],
        capsys,
        f"harv: error: --threads must be in [1, {top}], got {top + 1}",
    )
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        bad = compose(config_name="config", overrides=[f"threads={top + 1}"])
        good = compose(config_name="config", overrides=[f"threads={top}"])
    with pytest.raises(ValueError, match=rf"^threads must be in \[1, {top}\], got {top + 1}$"):
        validate_config(bad)
    assert validate_config(good).top["threads"] == top


def test_an_argparse_error_is_one_line_too(capsys):
    harv_refuses(["trim", "spin", "--de", "abc"], capsys, "'abc' is not a number")


@pytest.mark.parametrize(
    ("option", "value", "allowed"),
    [
        ("--thrust", "-1e6", "[0, 21400]"),
        ("--de", "40", "[-25, 10]"),
        ("--altitude", "-5", "[0, 60000]"),
    ],
)
def test_trim_spin_refuses_values_outside_their_range(option, value, allowed, capsys):
    harv_refuses(["trim", "spin", "--de", "-25", f"{option}={value}"], capsys, option, allowed)


@pytest.mark.parametrize("seed", ["-1", "9999999999"])
@pytest.mark.parametrize("command", ["evaluate", "optimal"])
def test_a_seed_outside_its_range_is_refused(command, seed, tmp_path, capsys):
    out = tmp_path / "r"
    harv_refuses([command, "--seed", seed, "--out", str(out)], capsys, "--seed", "[0, ")
    assert not out.exists()


def _states(tmp_path, name, writer):
    path = tmp_path / name
    writer(path)
    return path


@pytest.mark.parametrize(
    ("name", "writer", "needle"),
    [
        (
            "objects.npy",
            lambda p: np.save(p, np.array([{"a": 1}], dtype=object)),
            "is not a plain numeric array",
        ),
        ("strings.npy", lambda p: np.save(p, np.array([["a"] * 9])), "not a number type"),
        (
            "latin1.csv",
            lambda p: p.write_bytes("V,alpha\n\xe9".encode("latin-1")),
            "is not UTF-8 text",
        ),
        (
            "many.csv",
            lambda p: p.write_text("\n".join([ROW] * 20_001) + "\n"),
            "holds 20,001 rows; at most 20,000",
        ),
        ("many.npy", lambda p: np.save(p, np.zeros((20_001, 9))), "holds 20,001 rows"),
    ],
)
def test_initial_states_files_name_the_file_and_the_problem(name, writer, needle, tmp_path, capsys):
    path = _states(tmp_path, name, writer)
    out = tmp_path / "r"
    harv_refuses(
        ["evaluate", "--initial-states", str(path), "--out", str(out), "--no-progress"],
        capsys,
        needle,
        repr(str(path)),
    )
    assert not (out / "index.md").exists()


@pytest.mark.parametrize("content", ["[1, 2, 3]", '"text"', "{not json"])
def test_summarize_names_a_metrics_file_that_is_not_an_object(content, tmp_path, capsys):
    run = tmp_path / "sweep" / "0"
    run.mkdir(parents=True)
    (run / "metrics.json").write_text(content)
    harv_refuses(["summarize", str(tmp_path / "sweep")], capsys, str(run / "metrics.json"))
    assert not (tmp_path / "sweep" / "summary.csv").exists()


def test_summarize_of_a_file_is_one_line(tmp_path, capsys):
    f = tmp_path / "metrics.json"
    f.write_text(json.dumps([1, 2]))
    harv_refuses(["summarize", str(f)], capsys, "is not a directory")


def test_curves_refuses_a_tag_no_run_logged_and_writes_no_png(tmp_path, capsys):
    from torch.utils.tensorboard import SummaryWriter

    run = tmp_path / "run"
    with SummaryWriter(str(run / "tb")) as w:
        w.add_scalar("charts/fps", 1.0, 64)
    out = tmp_path / "c.png"
    harv_refuses(
        ["curves", f"a={run}", "--tags", "nope", "--out", str(out)], capsys, "'nope'", "charts/fps"
    )
    assert not out.exists()
    harv_refuses(["curves", f"a={run}", "--tags", ",", "--out", str(out)], capsys, "no tag")
    assert not out.exists()
