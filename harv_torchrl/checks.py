"""Config helpers shared by every layer: one-line value checks (the config dataclasses and
``train.py``'s validation) and Hydra nodes as plain dicts."""

from __future__ import annotations

import math
import numbers
from typing import Any

#: A check: (key, kind, low, high, low_open); kind "int" | "num" | "bool", None = unbounded.
Limit = tuple[str, str, "float | None", "float | None", bool]


def check_value(
    key: str, value, kind: str, lo=None, hi=None, lo_open: bool = False, *, error=ValueError
):
    """Raise ``error`` with one line naming ``key``, ``value`` and what is allowed, unless
    ``value`` is of ``kind`` ("int", "num" or "bool") and within ``[lo, hi]`` (``(lo, hi]``
    with ``lo_open``)."""
    if kind == "bool":
        if not isinstance(value, bool):
            raise error(f"{key} must be true or false, got {value!r}")
        return
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        what = "an integer" if kind == "int" else "a number"
        raise error(f"{key} must be {what}, got {value!r}")
    if kind == "int" and not float(value).is_integer():
        raise error(f"{key} must be an integer, got {value!r}")
    if not math.isfinite(float(value)):
        raise error(f"{key} must be finite, got {value!r}")
    low_bad = lo is not None and (value <= lo if lo_open else value < lo)
    high_bad = hi is not None and value > hi
    if low_bad or high_bad:
        lo_s = "(" if lo_open else "["
        lo_txt = "-inf" if lo is None else f"{lo:g}"
        hi_txt = "inf" if hi is None else f"{hi:g}"
        raise error(f"{key} must be in {lo_s}{lo_txt}, {hi_txt}], got {value!r}")


def plain(node: Any) -> dict:
    """A Hydra/OmegaConf node (resolved) or a mapping as a plain dict; ``None`` as ``{}``."""
    if node is None:
        return {}
    try:
        from omegaconf import OmegaConf

        if OmegaConf.is_config(node):
            return OmegaConf.to_container(node, resolve=True)
    except ImportError:  # pragma: no cover
        pass
    return dict(node)
