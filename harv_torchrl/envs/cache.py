"""The disk cache of computed banks (``$HARV_CACHE_DIR``, default ``~/.cache/harv_torchrl``):
every file is checked when it is read, and one that fails is recomputed with a one-line warning.

A cached record is a dict ``{"format", "fingerprint", "key", ...tensors}``: the plant's
fingerprint (:func:`~.initial_conditions.plant_fingerprint`) and the hash of the arguments it
was computed from are stored inside as well as in the file name, and :func:`load_record` checks
both, then each tensor's shape, dtype and finiteness (:func:`tensor_problem`). A truncated
file, a foreign pickle (``UnpicklingError``), a record of another plant or shape, a NaN: each is
a warning naming the file and the reason, and the caller recomputes and overwrites it. Files are
read with ``torch.load(weights_only=True)`` only.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

from ..outputs import warn, write_atomic


def load_data(path: Path):
    """``torch.load(path, weights_only=True)`` on the CPU, without the ``UserWarning`` PyTorch's
    restricted unpickler prints for a pickle protocol it did not write (the caller reports a
    refused file in one line of its own)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Detected pickle protocol", category=UserWarning)
        return torch.load(path, map_location="cpu", weights_only=True)


def tensor_problem(
    value: Any,
    name: str,
    shape: tuple[int | None, ...],
    *,
    dtype: torch.dtype | None = torch.float64,
    finite: bool = True,
) -> str | None:
    """Why ``value`` is not a tensor of ``shape`` (None: any size there), ``dtype`` and (with
    ``finite``) finite values; None when it is."""
    if not isinstance(value, torch.Tensor):
        return f"{name} is a {type(value).__name__}, not a tensor"
    if value.dim() != len(shape) or any(
        want is not None and got != want for got, want in zip(value.shape, shape)
    ):
        want = tuple("n" if s is None else s for s in shape)
        return f"{name} has shape {tuple(value.shape)}, expected {want}"
    if dtype is not None and value.dtype != dtype:
        return f"{name} has dtype {value.dtype}, expected {dtype}"
    if finite and value.is_floating_point() and not bool(torch.isfinite(value).all()):
        return f"{name} holds non-finite values"
    return None


def load_record(
    path: Path | None,
    *,
    fmt: str,
    fingerprint: str,
    key: str,
    check: Callable[[dict], str | None],
    what: str,
    legacy: Callable[[Any], dict | None] | None = None,
) -> dict | None:
    """The record at ``path`` if it is readable, of ``fmt``, ``fingerprint`` and ``key`` and
    ``check(record)`` finds nothing wrong; otherwise None, with one warning line (none when the
    file does not exist). ``legacy(obj)`` turns a file of the format before records (its
    fingerprint and key only in its name) into a record's fields, or None."""
    if path is None or not path.exists():
        return None
    try:
        obj = load_data(path)
    except Exception as err:  # truncated, not a torch file, a pickle of code (UnpicklingError)
        why = str(err).strip().splitlines()[0] if str(err).strip() else ""
        return _stale(path, what, f"unreadable ({type(err).__name__}: {why[:120]})")
    old = None
    if legacy is not None and not (isinstance(obj, dict) and "format" in obj):
        old = legacy(obj)
    if old is not None:
        obj = {"format": fmt, "fingerprint": fingerprint, "key": key, **old}
    if not isinstance(obj, dict) or obj.get("format") != fmt:
        return _stale(path, what, f"not a {fmt} record")
    if obj.get("fingerprint") != fingerprint or obj.get("key") != key:
        return _stale(path, what, "computed for another plant or other arguments")
    problem = check(obj)
    if problem is not None:
        return _stale(path, what, problem)
    return obj


def _stale(path: Path, what: str, why: str) -> None:
    warn(f"cached {what} {str(path)!r} is {why}; recomputing it")
    return None


def store_record(path: Path | None, record: dict) -> None:
    """Write ``record`` atomically (a read-only cache is skipped: the in-process cache still
    applies)."""
    if path is None:
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, lambda fh: torch.save(record, fh))
    except (OSError, ValueError):
        pass


__all__ = ["load_data", "load_record", "store_record", "tensor_problem"]
