"""The exported policy: ``policy.pt`` + ``config.yaml`` in a run directory, loadable by path alone.

``policy.pt`` holds the actor's weights, the net and env configs it was built from, and the
frozen observation-normalisation statistics; :func:`load_policy` rebuilds the deterministic
policy as a TensorDict module reading the *raw* ``"observation"``.
"""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.envs.transforms import VecNormV2

from . import checkpoint as ckpt
from .errors import ConfigError


def find_obs_norm(env) -> VecNormV2 | None:
    """The ``VecNormV2`` inside a transformed env, if any."""
    transform = getattr(env, "transform", None)
    if transform is None:
        return None
    for t in transform.modules():
        if isinstance(t, VecNormV2):
            return t
    return None


class _Normalize(torch.nn.Module):
    def __init__(self, loc: torch.Tensor, scale: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer("loc", loc)
        self.register_buffer("scale", scale)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return (obs - self.loc) / self.scale


def normalizer(
    loc: torch.Tensor, scale: torch.Tensor, out_key: str = "observation_norm"
) -> TensorDictModule:
    """``"observation"`` -> ``out_key`` as ``(observation - loc) / scale``: a policy's
    normalisation with fixed statistics (what :func:`load_policy` puts before the actor)."""
    return TensorDictModule(_Normalize(loc, scale), in_keys=["observation"], out_keys=[out_key])


def frozen_normalizer(norm: VecNormV2) -> TensorDictModule:
    """The observation statistics of a training env's ``VecNormV2`` as they are now, as the
    module :func:`export_policy` saves them for (the training actor reads ``"observation"``,
    normalised in place)."""
    obs = norm.in_keys.index("observation")
    key = norm.out_keys[obs]
    return normalizer(
        norm.loc["observation"].detach().clone(),
        norm.scale["observation"].detach().clone(),
        out_key=key,
    )


def export_policy(
    run_dir: Path,
    actor,
    env,
    cfg_yaml: str,
    net_cfg: dict,
    env_cfg: dict,
    frames: int,
    *,
    name: str = ckpt.POLICY_NAME,
) -> Path:
    """Write ``name`` (default ``policy.pt``, atomic) and ``config.yaml`` into ``run_dir``."""
    norm = find_obs_norm(env)
    loc = scale = None
    if norm is not None and norm.initialized:
        loc = norm.loc["observation"].detach().clone()
        scale = norm.scale["observation"].detach().clone()
    obj = {
        "format": ckpt.FORMAT,
        "kind": "policy",
        "actor": actor.state_dict(),
        "net_cfg": net_cfg,
        "env_cfg": env_cfg,
        "obs_loc": loc,
        "obs_scale": scale,
        "frames": frames,
    }
    path = ckpt.atomic_save(obj, Path(run_dir) / name)
    (Path(run_dir) / "config.yaml").write_text(cfg_yaml)
    return path


def load_policy(path: str | Path, *, device: str = "cpu", name: str = ckpt.POLICY_NAME):
    """Deterministic-capable actor reading the raw observation, from a run dir (its ``name``,
    ``policy.pt`` by default; ``best_policy.pt`` for the best evaluation) or a file.

    Returns ``(policy, info)``; ``policy`` is a ``TensorDictSequential`` (normalise, actor).
    Use under ``set_exploration_type(ExplorationType.DETERMINISTIC)`` for the mode action.
    """
    from ..envs import HarvSpinEnv
    from .networks import make_actor_critic

    obj = ckpt.load(path, name)
    if obj.get("kind") != "policy":
        raise ckpt.CheckpointError(f"{str(path)!r} holds a training checkpoint, not a policy")
    env_cfg = obj.get("env_cfg") or {}
    probe = HarvSpinEnv(
        num_envs=1,
        reset_mode="upset",
        seed=0,
        device=device,
        throttle=bool(env_cfg.get("throttle", False)),
    )
    try:
        actor, _ = make_actor_critic(obj["net_cfg"], probe, obs_key="observation_norm")
    except ConfigError as err:
        raise ckpt.CheckpointError(f"policy {str(path)!r} has a bad net config: {err}") from None
    actor.load_state_dict(obj["actor"])
    n = probe.observation_spec["observation"].shape[-1]
    loc = obj["obs_loc"] if obj["obs_loc"] is not None else torch.zeros(n)
    scale = obj["obs_scale"] if obj["obs_scale"] is not None else torch.ones(n)
    policy = TensorDictSequential(normalizer(loc.to(device), scale.to(device)), actor)
    return policy, {"frames": obj["frames"], "env_cfg": obj["env_cfg"], "net_cfg": obj["net_cfg"]}
