"""A training checkpoint (:func:`training_state`, read back by :func:`restore_training`): what a
resumed run needs (networks, optimiser, observation statistics, random generators, and the score of
the best policy so far with the evaluation settings it was scored under), written and read as
every checkpoint file is (:mod:`harv_torchrl.policies.checkpoint`: atomic, data only).
"""

from __future__ import annotations

import torch

from ..policies.checkpoint import FORMAT, CheckpointError, load, resolve


def training_state(
    *,
    frames: int,
    iteration: int,
    actor,
    critic,
    optimizer,
    obs_norm,
    env,
    config: str,
    best: dict | None = None,
    generators: dict | None = None,
) -> dict:
    """A training checkpoint (``kind: training``): the networks, the optimiser (PPO's Adam or
    the APG state), the observation normaliser, the torch and env generators, the config
    (YAML) and ``best`` (``{"score": [...], "selection": {...}}``: the score ``best_policy.pt``
    was kept with and the settings it was scored under,
    :func:`~.periodic_eval.selection_settings`; None until an evaluation keeps a policy) and
    the states of any other ``generators`` (``{name: torch.Generator}``, e.g. the colored
    exploration's), so a resumed run continues where this one stopped."""
    return {
        "format": FORMAT,
        "kind": "training",
        "frames": frames,
        "iteration": iteration,
        "actor": actor.state_dict(),
        "critic": critic.state_dict(),
        "optimizer": optimizer.state_dict(),
        "obs_norm": obs_norm.state_dict() if obs_norm is not None else None,
        "torch_rng": torch.get_rng_state(),
        "env_rng": env.base_env.rng.get_state(),
        "config": config,
        "best": best,
        "generators": {k: g.get_state() for k, g in (generators or {}).items()},
    }


def restore_training(
    path,
    *,
    actor,
    critic,
    optimizer,
    obs_norm,
    env,
    hidden: list,
    critic_input,
    action: str = "position",
    rate_scale: float = 1.0,
    generators: dict | None = None,
) -> tuple[int, int, dict]:
    """Load a :func:`training_state` into these objects (in place, generators included); returns
    its ``(frames, iteration, saved)``: ``saved`` its ``config`` (YAML), its ``best`` (None in
    a checkpoint written before it was stored) and the ``dir`` the checkpoint file is in. A
    policy export, networks of another shape (``hidden``, ``critic_input``, ``action``: this
    run's, named in the error; ``net.action`` and, for rates, ``net.rate_scale`` are compared with
    the saved config's too, since ``rate`` and ``position_observed`` networks have one shape),
    or a ``config`` or ``best`` of the wrong shape is a :class:`CheckpointError`. Each of
    ``generators`` that the checkpoint holds a state for gets it; the others (a checkpoint
    written before the generator existed, or without it) keep their own seeding."""
    file = resolve(path)
    obj = load(file)
    if obj.get("kind") != "training":
        raise CheckpointError(f"{str(path)!r} is a policy export, not a training checkpoint")
    was = _saved_action(obj.get("config"))
    if was is not None and (was[0] != action or (action == "rate" and was[1] != rate_scale)):
        raise CheckpointError(
            f"checkpoint {str(path)!r} was trained with net.action={was[0]}"
            + (f" net.rate_scale={was[1]}" if was[0] == "rate" else "")
            + f", this run has net.action={action}"
            + (f" net.rate_scale={rate_scale}" if action == "rate" else "")
            + ": resume with the net it was trained with"
        )
    try:
        actor.load_state_dict(obj["actor"])
        critic.load_state_dict(obj["critic"])
        optimizer.load_state_dict(obj["optimizer"])
    except (RuntimeError, ValueError, KeyError) as err:
        first = str(err).strip().splitlines()
        detail = next(
            (ln.strip() for ln in first if "size mismatch" in ln),
            first[0] if first else type(err).__name__,
        )
        raise CheckpointError(
            f"checkpoint {str(path)!r} does not fit this run's networks (net.hidden="
            f"{list(hidden)}, critic_input={critic_input}, net.action={action}): "
            f"{detail}; resume with the net it was trained with"
        ) from None
    if obs_norm is not None and obj["obs_norm"] is not None:
        obs_norm.load_state_dict(obj["obs_norm"])
    torch.set_rng_state(obj["torch_rng"])
    env.base_env.rng.set_state(obj["env_rng"])
    saved_generators = obj.get("generators") or {}
    for name, generator in (generators or {}).items():
        if name in saved_generators:
            generator.set_state(saved_generators[name])
    config, best = obj.get("config"), obj.get("best")
    if config is not None and not isinstance(config, str):
        raise CheckpointError(f"checkpoint {str(file)!r}: config is not YAML text")
    if best is not None and not _best_ok(best):
        raise CheckpointError(
            f"checkpoint {str(file)!r}: best is not {{'score': [numbers], 'selection': {{...}}}}"
        )
    saved = {"config": config, "best": best, "dir": file.parent}
    return int(obj["frames"]), int(obj["iteration"]), saved


def _saved_action(config) -> tuple[str, float] | None:
    """``(net.action, net.rate_scale)`` of a checkpoint's saved YAML config (the defaults where
    it names none), or None where it holds no readable config."""
    import yaml

    try:
        net = (yaml.safe_load(config) or {}).get("net") or {}
        return str(net.get("action", "position")), float(net.get("rate_scale", 1.0))
    except (yaml.YAMLError, AttributeError, TypeError, ValueError):
        return None  # no config, no net block, or a value that is not plain (an interpolation)


def _best_ok(best) -> bool:
    score = best.get("score") if isinstance(best, dict) else None
    return (
        isinstance(score, list)
        and 1 <= len(score) <= 4
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in score)
        and isinstance(best.get("selection"), dict)
    )
