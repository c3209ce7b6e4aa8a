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

from ..checks import ConfigError
from ..outputs import write_atomic
from . import checkpoint as ckpt
from .networks import MAX_LAYERS, MAX_WIDTH, make_actor_critic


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
    write_atomic(Path(run_dir) / "config.yaml", cfg_yaml)
    return path


#: Keys every ``policy.pt`` holds (:func:`export_policy`).
POLICY_KEYS: tuple[str, ...] = ("actor", "net_cfg", "env_cfg", "obs_loc", "obs_scale", "frames")


def _width(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= MAX_WIDTH


def check_policy_file(obj: dict, where: str) -> None:
    """Structural checks of a loaded policy record, before any network is built: the keys of
    :data:`POLICY_KEYS`, ``net_cfg.hidden`` a list of 1..:data:`~.networks.MAX_LAYERS` widths in
    1..:data:`~.networks.MAX_WIDTH` (the net config's caps; ``recurrent_size`` too), ``env_cfg``
    a mapping, ``frames`` a count, ``actor`` a mapping of finite float tensors. Raises
    :class:`CheckpointError` naming the file (``where``) and the bad entry."""

    def bad(what: str) -> ckpt.CheckpointError:
        return ckpt.CheckpointError(f"policy {where}: {what}")

    if obj.get("kind") != "policy":
        raise ckpt.CheckpointError(f"{where} holds a training checkpoint, not a policy")
    missing = [k for k in POLICY_KEYS if k not in obj]
    if missing:
        raise bad(f"lacks {', '.join(missing)}; it is not a policy.pt written by export_policy")
    net = obj["net_cfg"]
    if not isinstance(net, dict):
        raise bad(f"net_cfg is a {type(net).__name__}, not a mapping")
    hidden = net.get("hidden")
    if (
        not isinstance(hidden, (list, tuple))
        or not 1 <= len(hidden) <= MAX_LAYERS
        or not all(_width(w) for w in hidden)
    ):
        raise bad(
            f"net_cfg.hidden={hidden!r} is not a list of 1 to {MAX_LAYERS} layer widths, each "
            f"an integer in [1, {MAX_WIDTH}]"
        )
    if net.get("recurrent") and not _width(net.get("recurrent_size", 128)):
        raise bad(
            f"net_cfg.recurrent_size={net.get('recurrent_size')!r} is not an integer in "
            f"[1, {MAX_WIDTH}]"
        )
    if obj["env_cfg"] is not None and not isinstance(obj["env_cfg"], dict):
        raise bad(f"env_cfg is a {type(obj['env_cfg']).__name__}, not a mapping")
    frames = obj["frames"]
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 0:
        raise bad(f"frames={frames!r} is not a count of frames")
    actor = obj["actor"]
    if not isinstance(actor, dict) or not actor:
        raise bad("actor is not a mapping of weight tensors")
    for key, value in actor.items():
        if not isinstance(value, torch.Tensor) or not value.is_floating_point():
            raise bad(f"actor weight {key!r} is not a float tensor")
        if not bool(torch.isfinite(value).all()):
            raise bad(f"actor weight {key!r} holds non-finite values")


def _check_norm(obj: dict, n_obs: int, where: str) -> tuple[torch.Tensor, torch.Tensor]:
    """``obs_loc``, ``obs_scale`` as ``(n_obs,)`` finite tensors (scale > 0); None -> 0, 1."""
    out = []
    for key, default in (("obs_loc", torch.zeros(n_obs)), ("obs_scale", torch.ones(n_obs))):
        value = obj[key]
        if value is None:
            out.append(default)
            continue
        if not isinstance(value, torch.Tensor) or tuple(value.shape) != (n_obs,):
            shape = tuple(value.shape) if isinstance(value, torch.Tensor) else type(value).__name__
            raise ckpt.CheckpointError(
                f"policy {where}: {key} has shape {shape}, expected ({n_obs},) (the "
                "observation size)"
            )
        if not value.is_floating_point() or not bool(torch.isfinite(value).all()):
            raise ckpt.CheckpointError(f"policy {where}: {key} is not finite float values")
        if key == "obs_scale" and not bool((value > 0).all()):
            raise ckpt.CheckpointError(f"policy {where}: obs_scale has entries <= 0")
        out.append(value)
    return out[0], out[1]


def _check_weights(actor, weights: dict, where: str) -> None:
    """The file's actor tensors have exactly the keys and shapes of the net it describes."""
    want = {k: tuple(v.shape) for k, v in actor.state_dict().items()}
    got = {k: tuple(v.shape) for k, v in weights.items()}
    missing, extra = sorted(set(want) - set(got)), sorted(set(got) - set(want))
    if missing or extra:
        raise ckpt.CheckpointError(
            f"policy {where}: actor weights do not match its net_cfg (missing "
            f"{missing[:3] or 'none'}, unexpected {extra[:3] or 'none'})"
        )
    for key in want:
        if want[key] != got[key]:
            raise ckpt.CheckpointError(
                f"policy {where}: actor weight {key!r} has shape {got[key]}, its net_cfg "
                f"needs {want[key]}"
            )


def policy_file(path: str | Path, name: str | None = None) -> Path:
    """The file a policy path means: a file as it is; in a run directory its ``name``, or with
    no ``name`` its ``best_policy.pt`` (the policy the run chose on its validation split) where
    it has one, else its ``policy.pt`` (the final policy; the only one of an export or a run
    without evaluations). Raises :class:`CheckpointError` for a missing path or file."""
    p = Path(path).expanduser()
    if p.is_dir() and name is None:
        name = ckpt.BEST_POLICY_NAME if (p / ckpt.BEST_POLICY_NAME).is_file() else ckpt.POLICY_NAME
    return ckpt.resolve(p, name or ckpt.POLICY_NAME)


def check_position_policy(info: dict, what: str) -> None:
    """Raise :class:`CheckpointError` when a loaded policy observes its last command or
    commands surface rates (``net.action`` other than ``position``), for tools that fly its
    network on the eleven observations alone (``what``)."""
    action = (info.get("net_cfg") or {}).get("action", "position")
    if action != "position":
        raise ckpt.CheckpointError(
            f"{what} flies net.action=position policies; {info.get('file')!r} was trained with "
            f"net.action={action}: evaluate it with harv evaluate --controllers rl=PATH"
        )


def load_policy(path: str | Path, *, device: str = "cpu", name: str | None = None):
    """Deterministic-capable actor reading the raw observation, from a file or a run dir
    (:func:`policy_file`: its ``best_policy.pt`` where it has one, else ``policy.pt``; ``name``
    picks one).

    The file is checked before the network is built (:func:`check_policy_file`: keys, caps on
    its size), then every weight's shape against that network and ``obs_loc``/``obs_scale``
    against the observation size; any failure is a :class:`CheckpointError` naming the file.
    Returns ``(policy, info)``; ``policy`` is a ``TensorDictSequential`` (normalise, actor),
    ``info`` its ``frames``, ``env_cfg``, ``net_cfg`` and the ``file`` it was read from. A
    policy of ``net.action=position_observed`` or ``rate`` reads the observation with its last
    command appended, and a ``rate`` one writes rates (:func:`~.networks.command_policy` flies
    either in a position env).
    Use under ``set_exploration_type(ExplorationType.DETERMINISTIC)`` for the mode action.
    """
    from ..envs import HarvSpinEnv

    file = policy_file(path, name)
    obj = ckpt.load(file)
    where = repr(str(file))
    check_policy_file(obj, where)
    env_cfg = obj["env_cfg"] or {}
    probe = HarvSpinEnv(
        num_envs=1,
        reset_mode="upset",
        seed=0,
        device=device,
        throttle=bool(env_cfg.get("throttle", False)),
    )
    net_cfg = obj["net_cfg"] or {}
    if net_cfg.get("action", "position") != "position":
        from torchrl.envs import TransformedEnv

        from ..transforms.surface_rate import command_transform

        period = float(env_cfg.get("control_period") or 0.1)
        scale = float(net_cfg.get("rate_scale", 1.0))
        try:
            command = command_transform(net_cfg["action"], period, scale)
        except ValueError as err:
            raise ckpt.CheckpointError(f"policy {where} has a bad net config: {err}") from None
        probe = TransformedEnv(probe, command)
    n = probe.observation_spec["observation"].shape[-1]
    loc, scale = _check_norm(obj, n, where)
    try:
        actor, _ = make_actor_critic(obj["net_cfg"], probe, obs_key="observation_norm")
    except (ConfigError, TypeError, ValueError) as err:
        raise ckpt.CheckpointError(f"policy {where} has a bad net config: {err}") from None
    _check_weights(actor, obj["actor"], where)
    actor.load_state_dict(obj["actor"])
    policy = TensorDictSequential(normalizer(loc.to(device), scale.to(device)), actor)
    info = {"frames": obj["frames"], "env_cfg": obj["env_cfg"], "net_cfg": obj["net_cfg"]}
    return policy, info | {"file": str(file)}
