"""``harv export``: a trained policy as one self-contained file (a ``torch.export`` program, the
default; ONNX, converted from that program; or TorchScript, which torch now deprecates) for a
flight computer.

The exported module is the deterministic policy with everything inside: observation
normalisation, the MLP, the tanh squashing into the surface bounds. It reads the raw observation
``(N, 11)`` ``[V ft/s, alpha, beta rad, p, q, r rad/s, mu, gamma, alpha_d, beta_d, mu_d rad]``
(12 with the throttle) and returns the commands ``(N, 3)`` ``[de, da, dr]`` rad (4 with the
throttle, the last in [0, 1]), with a dynamic batch dimension. A policy that observes its last
command (``net.action=position_observed`` or ``rate``) reads 14 entries, the last three its
previous command ``[de_cmd, da_cmd, dr_cmd]`` in units of the largest deflection (the surfaces
at handover on the first call); a surface-rate one (``net.action=rate``) returns surface rates
``(N, 3)`` rad/s, and its metadata gives the integration rule. The metadata
holds the control period, the observation and action layouts with units, the frames trained and
a hash of the training config: for ``torch.export`` (``policy.pt2``) ``metadata.json`` among the
archive's extra files (``extra = {"metadata.json": ""}; program = torch.export.load(path,
extra_files=extra); program.module()(obs)``), for TorchScript the same inside its archive
(``torch.jit.load(path, _extra_files=extra)``), for ONNX the model's ``metadata_props`` (key
``harv_torchrl``; ``pip install -e '.[export]'``: onnx, onnxscript, onnxruntime).

Only MLP policies export today: a recurrent one (``net.recurrent``) would need its hidden state
in the interface, and is refused with a clear error.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import torch
from torch import nn

from ..dynamics.state import OBSERVATION_UNITS, observation_layout
from ..outputs import check_output_file, write_atomic
from ..policies.checkpoint import CheckpointError
from ..policies.networks import loc_scale_module, recurrent_module
from ..policies.policy_io import load_policy
from ..transforms.surface_rate import COMMAND_NAMES, COMMAND_UNIT, limits

FORMATS: tuple[str, ...] = ("export", "onnx", "torchscript")
SUFFIX = {"export": ".pt2", "torchscript": ".torchscript.pt", "onnx": ".onnx"}


def observation_names(throttle: bool = False) -> list[str]:
    """``"<name> <unit>"`` of each observation entry (:func:`observation_layout`)."""
    return [f"{k} {OBSERVATION_UNITS[k]}" for k in observation_layout(throttle)]


class DeterministicPolicy(nn.Module):
    """``(obs - loc) / scale`` -> MLP -> ``low + (high - low) (tanh + 1) / 2``."""

    def __init__(self, loc, scale, mlp: nn.Module, low, high) -> None:
        super().__init__()
        self.mlp = mlp
        for name, value in (("loc", loc), ("scale", scale), ("low", low), ("high", high)):
            self.register_buffer(name, value.detach().clone().float())

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        x = (observation - self.loc) / self.scale
        return self.low + (self.high - self.low) * (torch.tanh(self.mlp(x)) + 1.0) / 2.0


def deterministic_policy(path: str | Path) -> tuple[DeterministicPolicy, dict]:
    """The policy at ``path`` (a policy file, or a run directory: its ``best_policy.pt`` where
    it has one, else ``policy.pt``; :func:`~harv_torchrl.policies.policy_io.policy_file`) as
    one plain module + its info."""
    policy, info = load_policy(path)
    actor = policy[1]
    if recurrent_module(actor) is not None:
        raise ValueError(
            f"{str(path)!r} is a recurrent policy (net.recurrent="
            f"{info['net_cfg'].get('recurrent')!r}); only MLP policies export"
        )
    norm = policy[0].module
    body = loc_scale_module(actor).module
    spec = actor.spec["action"] if "action" in actor.spec.keys() else actor.spec
    return DeterministicPolicy(
        norm.loc, norm.scale, body[0], spec.space.low, spec.space.high
    ).eval(), info


def metadata(info: dict, run: str | Path) -> dict:
    env = info.get("env_cfg") or {}
    throttle = bool(env.get("throttle", False))
    cfg = Path(run) / "config.yaml" if Path(run).is_dir() else Path(run).with_name("config.yaml")
    digest = hashlib.sha256(cfg.read_bytes()).hexdigest() if cfg.exists() else None
    observation = observation_names(throttle)
    action = ["de rad", "da rad", "dr rad", *(("throttle 0..1",) if throttle else ())]
    command = {}  # how a policy that observes its last command is flown
    net = info.get("net_cfg") or {}
    kind = net.get("action", "position")
    if kind != "position":  # net.action=position_observed or rate: the last command observed
        observation += [f"{k} {COMMAND_UNIT}" for k in COMMAND_NAMES]
        lim = limits(rate_scale=net.get("rate_scale", 1.0))
        command = {
            "command": "the action is the surface command; the observation's *_cmd entries are "
            "the last command over its largest deflection (the surfaces at handover on the "
            "first call)",
            "surface_limits_rad": [lim["lo"].tolist(), lim["hi"].tolist()],
        }
    if kind == "rate":
        action = ["de_rate rad/s", "da_rate rad/s", "dr_rate rad/s"]
        command["command"] = (
            "u_k = clip(u_(k-1) + clip(action, -rate, rate) * control_period_s, lo, hi), "
            "u_(k-1) the last command (the observation's *_cmd entries times its largest "
            "deflection; the surfaces at handover on the first call)"
        )
        command["rate_limits_rad_s"] = lim["rate"].tolist()
    return {
        "format": "harv_torchrl policy",
        "control_period_s": env.get("control_period"),
        "observation": observation,
        "action": action,
        **command,
        "frames": info.get("frames"),
        # the file it was read from (a run directory's best_policy.pt where it has one)
        "source": Path(info["file"]).name if info.get("file") else None,
        "config_sha256": digest,
        "deterministic": "tanh(mean) squashed into the action bounds",
    }


def export(run: str | Path, fmt: str = "export", out: str | Path | None = None) -> Path:
    """Write the exported policy; returns its path. Bad formats or paths raise ``ValueError``."""
    if fmt not in FORMATS:
        raise ValueError(f"--format {fmt!r} is not one of {', '.join(FORMATS)}")
    run_path = Path(run)
    out = (
        Path(out)
        if out is not None
        else (run_path if run_path.is_dir() else run_path.parent) / f"policy{SUFFIX[fmt]}"
    )
    check_output_file(out, create=False)  # before the policy is loaded or traced
    try:
        module, info = deterministic_policy(run)
    except CheckpointError as err:
        raise ValueError(str(err)) from None
    n_obs = int(module.loc.shape[-1])
    meta = metadata(info, run)
    extra = {"metadata.json": json.dumps(meta)}
    if fmt == "export":
        program = exported_program(module, n_obs)
        write_atomic(out, lambda fh: torch.export.save(program, fh, extra_files=extra))
    elif fmt == "torchscript":
        scripted = torch.jit.trace(module, torch.zeros(1, n_obs))
        write_atomic(out, lambda fh: torch.jit.save(scripted, fh, _extra_files=extra))
    else:
        model = _export_onnx(module, n_obs, meta)
        write_atomic(out, model.SerializeToString())
    return out


def exported_program(module: nn.Module, n_obs: int) -> torch.export.ExportedProgram:
    """``torch.export.export`` of ``module`` with a dynamic batch dimension (traced at a batch of
    2: a batch of 1 would be specialised to 1)."""
    return torch.export.export(
        module,
        (torch.zeros(2, n_obs),),
        dynamic_shapes={"observation": {0: torch.export.Dim("batch")}},
    )


def _export_onnx(module: nn.Module, n_obs: int, meta: dict):
    """The ONNX ``ModelProto`` of ``module`` with ``meta`` in its ``metadata_props``."""
    try:
        import onnx  # noqa: F401  (the exporter needs it; checked here for a clear error)
    except ImportError:
        raise ValueError(
            "--format onnx needs onnx, onnxscript and onnxruntime: pip install -e '.[export]'"
        ) from None
    import contextlib
    import io
    import logging

    logging.getLogger("torch.onnx").setLevel(logging.ERROR)  # "torchvision is not installed"

    with contextlib.redirect_stdout(io.StringIO()):  # the exporter's progress lines
        program = torch.onnx.export(
            module,
            (torch.zeros(1, n_obs),),
            dynamo=True,
            input_names=["observation"],
            output_names=["action"],
            dynamic_shapes={"observation": {0: torch.export.Dim("batch")}},
        )
    model = program.model_proto
    entry = model.metadata_props.add()
    entry.key, entry.value = "harv_torchrl", json.dumps(meta)
    return model


__all__ = [
    "FORMATS",
    "DeterministicPolicy",
    "deterministic_policy",
    "export",
    "exported_program",
    "metadata",
]
