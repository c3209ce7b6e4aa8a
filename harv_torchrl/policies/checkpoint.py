"""The project's checkpoint files (a training checkpoint or a policy export): atomic writes and
data-only loads.

Atomic: written to a temporary file, fsync'ed, then renamed over the target, so a crash or
Ctrl-C mid-write leaves the previous file intact.

Loading is data, not code: every file is read with ``torch.load(weights_only=True)``, PyTorch's
restricted unpickler (tensors, containers, numbers and strings only). A file whose pickle needs
anything else (a class, a function, e.g. a planted ``os.system``) is refused with a
:class:`CheckpointError` naming the file and the global it asked for; nothing in it runs.

What a training checkpoint holds is :mod:`harv_torchrl.training.checkpoint`'s; a policy
export's, :mod:`.policy_io`'s.
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path
from typing import Any

import torch

from ..envs.cache import load_data
from ..outputs import write_atomic

CHECKPOINT_NAME = "checkpoint.pt"
POLICY_NAME = "policy.pt"
#: The policy a run keeps as its best on validation (``train.py``'s periodic evaluation).
BEST_POLICY_NAME = "best_policy.pt"
FORMAT = "harv_torchrl/checkpoint-v1"


class CheckpointError(RuntimeError):
    """A checkpoint that is missing, unreadable or not ours."""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def remove_stale_temporaries(path: str | Path) -> list[Path]:
    """Delete ``.<name>.tmp<pid>`` files next to ``path`` left by killed writers (their pid is
    no longer running); returns what was removed."""
    path = Path(path)
    removed = []
    for tmp in path.parent.glob(f".{path.name}.tmp*"):
        suffix = tmp.name.rsplit(".tmp", 1)[-1]
        if suffix.isdigit() and int(suffix) != os.getpid() and not _alive(int(suffix)):
            try:
                tmp.unlink()
                removed.append(tmp)
            except OSError:
                pass
    return removed


def atomic_save(obj: Any, path: str | Path) -> Path:
    """``torch.save`` to ``path`` atomically (:func:`harv_torchrl.outputs.write_atomic`: a
    same-directory temp file + ``os.replace``, a planted symbolic link refused); first removes
    temporaries that a killed earlier writer left behind."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    return write_atomic(path, lambda fh: torch.save(obj, fh))


def resolve(path: str | Path, name: str = CHECKPOINT_NAME) -> Path:
    """A checkpoint file from a file path or a run directory holding ``name``."""
    p = Path(path).expanduser()
    if p.is_dir():
        cand = p / name
        if not cand.exists():
            raise CheckpointError(f"no {name} in run directory {str(p)!r}")
        return cand
    if not p.exists():
        raise CheckpointError(f"checkpoint {str(p)!r} does not exist")
    return p


def load(path: str | Path, name: str = CHECKPOINT_NAME) -> dict:
    """Load and check a checkpoint written by this project."""
    p = resolve(path, name)
    try:
        obj = load_data(p)
    except pickle.UnpicklingError as err:  # the restricted unpickler met a non-data global
        first = str(err).strip().splitlines()
        why = next(
            (ln.strip() for ln in first if "GLOBAL" in ln or "global" in ln),
            first[0] if first else "",
        )
        raise CheckpointError(
            f"refusing to load {str(p)!r}: it is not plain data (tensors, "
            f"numbers, strings, containers) and loading it could run code; "
            f"{why}"
        ) from None
    except Exception as err:  # truncated, not a torch file, ...
        raise CheckpointError(
            f"checkpoint {str(p)!r} is corrupt or unreadable: {type(err).__name__}: {err}"
        ) from None
    if not isinstance(obj, dict) or obj.get("format") != FORMAT:
        raise CheckpointError(f"{str(p)!r} is not a harv_torchrl checkpoint")
    return obj
