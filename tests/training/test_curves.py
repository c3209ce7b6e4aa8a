"""``harv curves``: runs' TensorBoard scalars side by side in one PNG."""

from __future__ import annotations

from harv_torchrl.cli import main as harv
from harv_torchrl.training.curves import read_scalars


def test_curves_reads_the_runs_events_and_writes_a_png(tiny_run, tmp_path, capsys):
    scalars = read_scalars(tiny_run, ("charts/fps", "no/such_tag"))
    steps, values = scalars["charts/fps"]
    assert steps == [64, 128] and all(v > 0 for v in values) and "no/such_tag" not in scalars
    out = tmp_path / "c.png"
    assert (
        harv(
            ["curves", f"a={tiny_run}", f"b={tiny_run}", "--tags", "charts/fps", "--out", str(out)]
        )
        == 0
    )
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_bad_run_specs_are_one_line(tmp_path, capsys):
    assert harv(["curves", str(tmp_path)]) == 2
    assert "is not NAME=RUN_DIR" in capsys.readouterr().err
    assert harv(["curves", f"x={tmp_path}"]) == 2
    assert "no TensorBoard events" in capsys.readouterr().err
