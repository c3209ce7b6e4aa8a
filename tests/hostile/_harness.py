"""What every hostile case asserts: exit code 2, exactly one line on stderr naming the bad
value, no traceback."""

from __future__ import annotations

import hashlib
from pathlib import Path

from harv_torchrl.cli import main as harv


def refused(code: int, err: str, *needles: str) -> None:
    """Exit code 2, one stderr line (``harv: error: ...`` / ``train.py: error: ...``) holding
    every ``needle``, and no traceback."""
    assert code == 2, err
    assert "Traceback" not in err, err
    lines = err.strip("\n").splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(("harv: error: ", "train.py: error: ")), err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def run_harv(argv: list[str], capsys) -> tuple[int, str]:
    """``harv argv`` in this process; returns ``(exit code, stderr)`` (argparse's exits too)."""
    capsys.readouterr()
    try:
        code = harv(argv)
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err


def harv_refuses(argv: list[str], capsys, *needles: str) -> str:
    code, err = run_harv(argv, capsys)
    refused(code, err, *needles)
    return err


def one_warning(err: str, *needles: str) -> None:
    """Exactly one stderr line, a ``harv_torchrl: warning:`` holding every needle."""
    assert "Traceback" not in err, err
    lines = err.strip("\n").splitlines()
    assert len(lines) == 1 and lines[0].startswith("harv_torchrl: warning: "), err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def digest(root: Path) -> dict[str, str]:
    """Every file under ``root`` -> its SHA-256 (to show nothing outside an output dir moved)."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and not p.is_symlink()
    }
