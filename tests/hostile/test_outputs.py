"""Family A: outputs are checked before any work; run and report files are written atomically
and never through a planted symbolic link; a run directory is locked and not reused for
another config."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from harv_torchrl.outputs import OutputError, check_output_dir, write_atomic
from harv_torchrl.training.run_dir import RUN_FILES, check_reuse, check_run_dir, preflight

from ._harness import digest, harv_refuses, refused

ROOT = Path(__file__).resolve().parents[2]
CONF = ROOT / "harv_torchrl" / "conf"
SHIPPED = ROOT / "docs" / "policies" / "generalist"


@pytest.fixture
def a_file(tmp_path) -> Path:
    f = tmp_path / "a_file"
    f.write_text("not a directory\n")
    return f


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "--no-progress", "--out"],
        ["simulate", "--seconds", "600", "--out"],
        ["optimal", "--no-compile", "--out"],
    ],
    ids=["evaluate", "simulate", "optimal"],
)
@pytest.mark.parametrize("where", ["under_a_file", "proc"])
def test_an_out_dir_that_cannot_be_made_is_one_line_before_any_flight(argv, where, a_file, capsys):
    out = str(a_file / "report") if where == "under_a_file" else "/proc/x/report"
    harv_refuses([*argv, out], capsys, "--out", repr(out))
    assert a_file.read_text() == "not a directory\n"


def test_an_out_that_is_an_existing_file_is_refused(a_file, capsys):
    harv_refuses(["evaluate", "--no-progress", "--out", str(a_file)], capsys, "is a file")


@pytest.mark.parametrize("out", ["/proc/p.pt", "DIR/no/p.pt"])
def test_export_checks_its_out_before_loading_the_policy(out, tmp_path, capsys):
    out = out.replace("DIR", str(tmp_path))
    harv_refuses(["export", str(SHIPPED), "--out", out], capsys, repr(out))


def test_curves_checks_its_out_before_reading_any_run(a_file, tmp_path, capsys):
    out = str(a_file / "c.png")
    harv_refuses(["curves", f"x={tmp_path}", "--out", out], capsys, repr(out))


def test_write_atomic_refuses_a_planted_link_and_leaves_its_target(tmp_path):
    outside = tmp_path / "outside.txt"
    outside.write_text("precious")
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").symlink_to(outside)
    with pytest.raises(OutputError, match="symbolic link"):
        write_atomic(out / "metrics.json", "{}")
    assert outside.read_text() == "precious"
    assert [p.name for p in out.iterdir()] == ["metrics.json"]  # no temporary left behind
    write_atomic(out / "fresh.json", "{}")  # and an ordinary file is written
    assert (out / "fresh.json").read_text() == "{}"


def test_check_output_dir_makes_parents_and_names_the_option(tmp_path, a_file):
    assert check_output_dir(tmp_path / "x" / "y").is_dir()
    with pytest.raises(OutputError, match=r"^hydra.run.dir '.*' cannot be created"):
        check_output_dir(a_file / "run", "hydra.run.dir")


def test_evaluate_refuses_a_planted_report_link_before_flying(tmp_path, capsys):
    outside = tmp_path / "outside.md"
    outside.write_text("precious")
    out = tmp_path / "report"
    out.mkdir()
    (out / "metrics.md").symlink_to(outside)
    harv_refuses(
        ["evaluate", "--no-progress", "--out", str(out)], capsys, "metrics.md", "symbolic link"
    )
    assert outside.read_text() == "precious"


@pytest.mark.parametrize("planted", ["config.yaml", "metrics.json", ".hydra/overrides.yaml"])
def test_a_run_dir_with_planted_links_is_refused_and_their_targets_unchanged(tmp_path, planted):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "victim").write_text("precious")
    before = digest(outside)
    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    (run / planted).symlink_to(outside / "victim")
    with pytest.raises(OutputError, match=f"'{run / planted}': it is a symbolic link"):
        preflight([f"hydra.run.dir={run}"], CONF)
    with pytest.raises(OutputError, match="symbolic link"):
        check_run_dir(run)
    assert digest(outside) == before


def test_train_py_refuses_planted_links_in_one_line_before_hydra_writes(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    for name in ("config.yaml", "metrics.json"):
        (outside / name).write_text(f"precious {name}")
    before = digest(outside)
    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    (run / "config.yaml").symlink_to(outside / "config.yaml")
    (run / "metrics.json").symlink_to(outside / "metrics.json")
    (run / ".hydra" / "config.yaml").symlink_to(outside / "config.yaml")
    proc = subprocess.run(
        [sys.executable, str(ROOT / "train.py"), f"hydra.run.dir={run}", "threads=1"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    refused(proc.returncode, proc.stderr, "symbolic link", str(run))
    assert digest(outside) == before
    assert sorted(p.name for p in run.iterdir()) == [".hydra", "config.yaml", "metrics.json"]


def test_every_run_file_name_is_checked():
    assert {"config.yaml", "metrics.json", "policy.pt", "checkpoint.pt"} <= set(RUN_FILES)
    assert {"best_metrics.json", ".hydra/overrides.yaml", "tb"} <= set(RUN_FILES)


def test_a_locked_run_dir_is_refused_in_one_line(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            textwrap.dedent(
                f"""
                import fcntl, os, sys, time
                fd = os.open({str(run / ".lock")!r}, os.O_RDWR | os.O_CREAT)
                fcntl.flock(fd, fcntl.LOCK_EX)
                print("locked", flush=True)
                sys.stdin.read()
                """
            ),
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(OutputError, match="is in use by another process") as err:
            preflight([f"hydra.run.dir={run}"], CONF)
        assert "\n" not in str(err.value) and str(run) in str(err.value)
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)
    lock = preflight([f"hydra.run.dir={run}"], CONF)  # free again once the holder exits
    lock.release()


CFG = "seed: 0\nthreads: 1\nresume: null\nnet:\n  hidden: [8, 8]\n"


def test_a_finished_run_dir_is_not_reused_for_another_config(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text(CFG)
    check_reuse(CFG.replace("threads: 1", "threads: 2"), None, run)  # plumbing: allowed
    with pytest.raises(OutputError, match=r"another config \(net.hidden: \[8, 8\] there"):
        check_reuse(CFG.replace("[8, 8]", "[16, 16]"), None, run)
    check_reuse(CFG.replace("[8, 8]", "[16, 16]"), str(run), run)  # resume= that run: allowed
    check_reuse(CFG, None, run)  # the same config again: allowed
    (run / ".hydra").mkdir()
    (run / ".hydra" / "overrides.yaml").write_text("- net.hidden=[8,8]\n- threads=1\n")
    preflight([f"hydra.run.dir={run}", "net.hidden=[8,8]", "threads=2"], CONF).release()
    differ = r"other overrides \(only there: net.hidden=\[8,8\]; only now: net.hidden=\[16"
    with pytest.raises(OutputError, match=differ):
        preflight([f"hydra.run.dir={run}", "net.hidden=[16,16]"], CONF)
    preflight([f"hydra.run.dir={run}", "net.hidden=[16,16]", f"resume={run}"], CONF).release()
    (run / "config.yaml").write_text("- a list\n")
    with pytest.raises(OutputError, match="not a run config"):
        check_reuse(CFG, None, run)
