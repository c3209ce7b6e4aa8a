"""Config helpers shared by every layer: one-line value checks, the typed schema of a config
block (:class:`Field`, :func:`check_block`: the net's keys in
:mod:`harv_torchrl.policies.networks`, the training config's other groups in
:mod:`harv_torchrl.training.schema`, the env's fields in :mod:`harv_torchrl.envs.options`),
Hydra nodes as plain dicts, and :class:`ConfigError`, what the net and training configs raise.

Every error is one line naming the key, the bad value and what is allowed."""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any


class ConfigError(ValueError):
    """A configuration value that is out of range or unknown."""


def require(cond: bool, message: str) -> None:
    """Raise :class:`ConfigError` with ``message`` unless ``cond``."""
    if not cond:
        raise ConfigError(message)


#: A check: (key, kind, low, high, low_open); kind "int" | "num" | "bool", None = unbounded.
Limit = tuple[str, str, "float | None", "float | None", bool]

#: Marks a :class:`Field` without a default (the key must be given).
REQUIRED: Any = object()


def _range(lo, hi, lo_open: bool) -> str:
    lo_txt = "-inf" if lo is None else f"{lo:g}"
    hi_txt = "inf" if hi is None else f"{hi:g}"
    return f"{'(' if lo_open else '['}{lo_txt}, {hi_txt}]"


def check_value(
    key: str, value, kind: str, lo=None, hi=None, lo_open: bool = False, *, error=ValueError
):
    """Raise ``error`` with one line naming ``key``, ``value`` and what is allowed, unless
    ``value`` is of ``kind`` ("int", "num" or "bool") and within ``[lo, hi]`` (``(lo, hi]``
    with ``lo_open``). An "int" must be an integer (not 4.0: a count given as a float is a
    typo the value would carry on), a "num" any finite real number."""
    if kind == "bool":
        if not isinstance(value, bool):
            raise error(f"{key} must be true or false, got {value!r}")
        return
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise error(f"{key} must be an integer, got {_short(value)}")
        value = int(value)  # compared exactly: a 400-digit integer is out of range, not an error
    else:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise error(f"{key} must be a number, got {_short(value)}")
        try:
            finite = math.isfinite(float(value))
        except OverflowError:  # an integer beyond any float
            finite = False
        if not finite:
            raise error(f"{key} must be finite, got {_short(value)}")
    low_bad = lo is not None and (value <= lo if lo_open else value < lo)
    high_bad = hi is not None and value > hi
    if low_bad or high_bad:
        raise error(f"{key} must be in {_range(lo, hi, lo_open)}, got {_short(value)}")


def _short(value, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters (a 400-digit seed stays one short line)."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 3]}... ({len(text)} characters)"


@dataclass(frozen=True)
class Field:
    """One key of a config block: its ``kind`` ("int", "num", "bool", "str", "ints": a list of
    integers, or "any"), the range ``[lo, hi]`` (``lo_open``: ``(lo, hi]``) of numbers and of
    every entry of "ints", ``choices`` (for "str" and any kind), whether ``null`` is allowed,
    ``max_len`` of a list, and the ``default`` filled in when the key is absent
    (:data:`REQUIRED`: none)."""

    kind: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple = ()
    null: bool = False
    max_len: int | None = None
    default: Any = REQUIRED

    def check(self, key: str, value, error=ValueError):
        """``value`` (ints normalised to ``int``) or ``error`` naming ``key``."""
        if value is None:
            if self.null:
                return None
            raise error(f"{key} must not be null{self._allowed()}")
        if self.choices and self.kind in ("str", "any"):
            if value not in self.choices:
                raise error(f"{key}={_short(value)} is not one of {self._choices()}")
            return value
        if self.kind == "any":
            return value
        if self.kind == "str":
            if not isinstance(value, str):
                raise error(f"{key} must be a string, got {_short(value)}")
            return value
        if self.kind == "ints":
            if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
                raise error(f"{key} must be a list of integers, got {_short(value)}")
            if not value or (self.max_len is not None and len(value) > self.max_len):
                raise error(
                    f"{key} must have 1 to {self.max_len or 'any number of'} entries, got "
                    f"{len(value)}"
                )
            for i, v in enumerate(value):
                check_value(f"{key}[{i}]", v, "int", self.lo, self.hi, self.lo_open, error=error)
            return [int(v) for v in value]
        check_value(key, value, self.kind, self.lo, self.hi, self.lo_open, error=error)
        if self.choices and value not in self.choices:
            raise error(f"{key}={_short(value)} is not one of {self._choices()}")
        return int(value) if self.kind == "int" else value

    def _choices(self) -> str:
        return ", ".join(repr(c) if not isinstance(c, str) else c for c in self.choices)

    def _allowed(self) -> str:
        return f" (one of {self._choices()})" if self.choices else ""


#: A block's schema: each key's :class:`Field`, or the schema of a nested block.
Schema = Mapping[str, "Field | Schema"]
#: torch CPU threads: ``train.py``'s ``threads`` and ``harv --threads``.
THREADS: Field = Field("int", 1, 1024)


def check_block(prefix: str, node: Any, schema: Schema, *, error=ValueError) -> dict:
    """``node`` checked against ``schema`` and completed with the defaults, as a plain dict;
    the first unknown key, missing key, wrong type, out-of-range value or bad choice raises
    ``error`` with one line naming it (``prefix`` + key, e.g. ``algo.teacher.lr``)."""
    where = prefix.rstrip(".") or "the config"
    if node is None:
        node = {}
    if not isinstance(node, Mapping):
        raise error(f"{where} must be a mapping of {', '.join(schema)}, got {_short(node)}")
    unknown = [k for k in node if k not in schema]
    if unknown:
        raise error(
            f"{prefix}{unknown[0]} is not an option of {where}; choose from "
            f"{', '.join(sorted(schema))}"
        )
    out = {}
    for key, spec in schema.items():
        if isinstance(spec, Field):
            if key not in node:
                if spec.default is REQUIRED:
                    raise error(f"{prefix}{key} is missing from {where}")
                out[key] = spec.default
                continue
            out[key] = spec.check(f"{prefix}{key}", node[key], error)
        else:
            out[key] = check_block(f"{prefix}{key}.", node.get(key), spec, error=error)
    return out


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
