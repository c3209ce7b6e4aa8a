"""``torch.compile`` with an eager fallback, for the plant's step functions.

The env's plant step and the optimiser's knot step are compiled on their first call (tens of
seconds on a CPU, once per process and shape); where compilation or the compiled code fails (no
C++ compiler, an unsupported backend) they warn once and run eagerly from then on, with the same
results.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable


class LazyCompiled:
    """``fn`` through ``torch.compile(fn, dynamic=False, mode=mode)`` from its first call, or
    ``fn`` itself when ``enabled`` is false or compiling failed. ``mode`` ``True``/``"default"``
    is inductor's default; ``what`` names the function in the warning."""

    def __init__(
        self,
        fn: Callable,
        *,
        enabled: bool = True,
        mode: bool | str | None = None,
        what: str = "the plant step",
    ) -> None:
        self.fn, self.what = fn, what
        self.mode = None if mode in (None, True, "default") else mode
        self.enabled = bool(enabled)
        self._compiled: Callable | None = None

    def __call__(self, *args, **kwargs):
        if not self.enabled:
            return self.fn(*args, **kwargs)
        if self._compiled is None:
            import torch

            self._compiled = torch.compile(self.fn, dynamic=False, mode=self.mode)
        try:
            return self._compiled(*args, **kwargs)
        except Exception as err:  # no C++ compiler, unsupported backend, ...
            warnings.warn(
                f"torch.compile of {self.what} failed ({type(err).__name__}: {err}); "
                "integrating eagerly",
                stacklevel=2,
            )
            self.enabled, self._compiled = False, None
            return self.fn(*args, **kwargs)

    @property
    def __name__(self) -> str:  # the wrapped function's name, for messages
        return getattr(self.fn, "__name__", type(self).__name__)
