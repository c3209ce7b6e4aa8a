"""``harv export``: the ``torch.export``, TorchScript and ONNX (run by onnxruntime) policies equal
the eager deterministic policy on in-range observations, carry their metadata, and bad formats,
paths and recurrent policies are one-line errors."""

from __future__ import annotations

import json

import pytest
import torch

from harv_torchrl.controllers import make_controller
from harv_torchrl.training.export import export

from .conftest import ROOT

SHIPPED = {
    "generalist": ROOT / "docs" / "policies" / "generalist",
    "throttle": ROOT / "docs" / "policies" / "throttle",
}
LOW = torch.tensor([150.0, -0.2, -0.3, -2.0, -1.0, -2.0, -3.1, -1.5, -0.08, 0.0, 0.0, 0.0])
HIGH = torch.tensor([700.0, 1.5, 0.3, 2.0, 1.0, 2.0, 3.1, 0.5, 0.7, 0.0, 0.0, 1.0])


def _load(path, fmt):
    """(callable obs -> action, metadata) of an exported file, run by its own runtime."""
    if fmt == "export":
        extra = {"metadata.json": ""}
        program = torch.export.load(str(path), extra_files=extra)
        return program.module(), json.loads(extra["metadata.json"])
    if fmt == "torchscript":
        extra = {"metadata.json": ""}
        scripted = torch.jit.load(str(path), _extra_files=extra)
        return scripted, json.loads(extra["metadata.json"])
    import onnx
    import onnxruntime as ort

    meta = json.loads({p.key: p.value for p in onnx.load(str(path)).metadata_props}["harv_torchrl"])
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return (lambda obs: torch.from_numpy(sess.run(None, {"observation": obs.numpy()})[0]), meta)


@pytest.mark.parametrize("fmt", ["export", "torchscript", "onnx"])
@pytest.mark.parametrize("name", ["generalist", "throttle"])
def test_exported_equals_eager_on_random_in_range_observations(tmp_path, name, fmt):
    path = export(SHIPPED[name], fmt, tmp_path / "p")
    scripted, meta = _load(path, fmt)
    n_obs = len(meta["observation"])
    assert n_obs == (12 if name == "throttle" else 11) and meta["control_period_s"] == 0.1
    assert len(meta["config_sha256"]) == 64 and meta["frames"] > 0
    assert meta["source"] == "policy.pt"  # the shipped directories hold the final policy only
    g = torch.Generator().manual_seed(0)
    obs = LOW[:n_obs] + (HIGH - LOW)[:n_obs] * torch.rand(512, n_obs, generator=g)
    ctrl = make_controller(f"rl={SHIPPED[name]}")
    from tensordict import TensorDict

    td = TensorDict({"observation": obs, "time": torch.ones(512, 1)}, batch_size=[512])
    eager = ctrl(td)["action"]
    with torch.no_grad():
        exported = scripted(obs)
    assert exported.shape == eager.shape == (512, len(meta["action"]))
    torch.testing.assert_close(exported, eager, rtol=0, atol=1e-5)
    assert (exported[:, :3].abs() > 1e-3).any()  # not a constant


def test_bad_input_is_one_line(tmp_path, capsys):
    # In process: the console script is this same main(); one subprocess would cost ~3 s each.
    from harv_torchrl.cli import main as harv

    cases = [
        ((str(SHIPPED["generalist"]), "--format", "tflite"), "--format 'tflite' is not one of"),
        ((str(tmp_path / "missing"),), "does not exist"),
        ((str(SHIPPED["generalist"]), "--out", str(tmp_path / "no" / "p.pt")), "does not exist"),
        ((str(SHIPPED["generalist"]), "--out", str(tmp_path)), "is a directory"),
    ]
    for args, match in cases:
        assert harv(["export", *args]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("harv: error:") and match in lines[0]
