"""Two array namespaces, so that the task's formulas are written once.

The env's termination, reward terms, recovered condition, latch and observation
(:mod:`harv_torchrl.envs.terms`, :mod:`~harv_torchrl.envs.latch`, :mod:`~harv_torchrl.envs.task`)
and the reward transforms (:mod:`harv_torchrl.transforms`) take a namespace ``xp`` and call
only its functions and Python's operators (``+ - * / ** < & |``, ``abs``), which tensors,
NumPy arrays and floats all implement:

- :data:`TORCH`: a batch of N aircraft, each scalar an ``(N, 1)`` tensor, each vector ``(N, n)``
  (the batched env, on every device, with autograd and ``torch.compile``);
- :data:`SCALAR`: one aircraft, each scalar a Python ``float`` (or ``bool``), each vector a
  float64 NumPy array ``(n,)`` (the single-aircraft fast path, :mod:`harv_torchrl.envs.single`).

The functions here are the operations the operators do not cover (reductions over the last
axis, ``where``, the angle wrap, ...). Each of :data:`TORCH`'s is one torch call, so a formula
on tensors is the torch code it reads as: differentiable, and compiled with the plant by
``torch.compile``.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from .dynamics.frames import wrap_angle as _wrap_angle

_TWO_PI = 2.0 * math.pi


class _Torch:
    """Batched: scalars ``(N, 1)``, vectors ``(N, n)`` tensors."""

    name = "torch"
    sqrt, sin, log1p, where, round = torch.sqrt, torch.sin, torch.log1p, torch.where, torch.round
    maximum, minimum, clamp_min = torch.maximum, torch.minimum, torch.clamp_min
    wrap_angle = staticmethod(_wrap_angle)

    @staticmethod
    def unbind(v):
        """The ``n`` entries of vectors ``(N, n)``, ``(N, 1)`` each."""
        return v.split(1, dim=-1)

    @staticmethod
    def columns(v):
        """:meth:`unbind` as ``v[:, i : i + 1]`` views (the env's ``("flight", name)``)."""
        return [v[:, i : i + 1] for i in range(v.shape[-1])]

    @staticmethod
    def sum(v):
        return v.sum(-1, keepdim=True)

    @staticmethod
    def amax(v):
        return v.amax(-1, keepdim=True)

    @staticmethod
    def concat(parts):
        return torch.cat(parts, -1)

    @staticmethod
    def logical_not(b):
        return ~b

    @staticmethod
    def as_float(b, like):
        """A bool as a number in the dtype of ``like``."""
        return b.to(like.dtype)

    @staticmethod
    def zeros_like(like):
        return torch.zeros_like(like)

    @staticmethod
    def ones_like(like):
        return torch.ones_like(like)

    @staticmethod
    def zeros_int(like):
        return torch.zeros_like(like, dtype=torch.int64)

    @staticmethod
    def all_finite(x):
        """Whether every entry of each row of ``x`` ``(N, n)`` is finite, ``(N, 1)``."""
        return torch.isfinite(x).all(-1, keepdim=True)

    @staticmethod
    def nan_to_zero(x):
        return x.nan_to_num(0.0)

    @staticmethod
    def clip(x, lo, hi):
        return x.clamp(lo, hi)

    @staticmethod
    def expand_as(x, like):
        return x.expand_as(like)


class _Scalar:
    """One aircraft: scalars Python floats and bools, vectors float64 NumPy arrays ``(n,)``."""

    name = "scalar"
    sqrt, sin, log1p, round = math.sqrt, math.sin, math.log1p, round
    maximum, minimum = np.maximum, np.minimum

    @staticmethod
    def where(cond, a, b):
        return a if cond else b

    @staticmethod
    def clamp_min(x, lo):
        return max(x, lo)

    @staticmethod
    def wrap_angle(x):
        """:func:`~harv_torchrl.dynamics.frames.wrap_angle` on a float (Python's ``%`` takes the
        sign of the divisor, as ``torch.remainder`` does)."""
        return (x + math.pi) % _TWO_PI - math.pi

    @staticmethod
    def unbind(v):
        return v.tolist() if isinstance(v, np.ndarray) else tuple(v)

    columns = unbind

    @staticmethod
    def sum(v):
        return sum(v.tolist())

    @staticmethod
    def amax(v):
        return max(v.tolist())

    @staticmethod
    def concat(parts):
        out: list[float] = []
        for p in parts:
            if isinstance(p, np.ndarray):
                out.extend(p.tolist())
            elif isinstance(p, (list, tuple)):
                out.extend(p)
            else:
                out.append(float(p))
        return np.array(out)

    @staticmethod
    def logical_not(b):
        return not b

    @staticmethod
    def as_float(b, like):
        return float(b)

    @staticmethod
    def zeros_like(like):
        return 0.0

    @staticmethod
    def ones_like(like):
        return 1.0

    @staticmethod
    def zeros_int(like):
        return 0

    @staticmethod
    def all_finite(x):
        return math.isfinite(x.sum())

    @staticmethod
    def nan_to_zero(x):
        return 0.0 if x != x else x

    @staticmethod
    def clip(x, lo, hi):
        return min(max(x, lo), hi)

    @staticmethod
    def expand_as(x, like):
        return x


#: The batched namespace (torch tensors).
TORCH = _Torch()
#: The one-aircraft namespace (floats and small float64 arrays).
SCALAR = _Scalar()

__all__ = ["SCALAR", "TORCH"]
