"""Graceful stops of a training loop: SIGINT/SIGTERM set a flag that the loop checks after each
iteration (it then checkpoints and exits); a second signal interrupts at once, and so does the
first one inside :meth:`StopFlag.immediate` (work before the first iteration, which a
checkpoint would not keep)."""

from __future__ import annotations

import signal
from contextlib import contextmanager

from tqdm import tqdm


class StopFlag:
    """SIGINT/SIGTERM set a flag; the loop checkpoints and exits after the current iteration.
    A second signal interrupts at once (the last checkpoint is still intact), and so does the
    first inside :meth:`immediate`."""

    def __init__(self) -> None:
        self.stop = False
        self._immediate = False
        self._old = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread (e.g. a joblib worker thread)
                pass
        return self

    @contextmanager
    def immediate(self):
        """Within it the first signal interrupts at once (``KeyboardInterrupt``): for work that
        polls no flag and that a checkpoint would not keep (the demonstrations' bound)."""
        before, self._immediate = self._immediate, True
        try:
            yield self
        finally:
            self._immediate = before

    def _handle(self, signum, frame):
        if self.stop or self._immediate:
            self.stop = True
            raise KeyboardInterrupt
        self.stop = True
        tqdm.write(f"signal {signum}: checkpointing after this iteration (again to abort)")

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)
