"""Graceful stops of a training loop: SIGINT/SIGTERM set a flag that the loop checks after each
iteration (it then checkpoints and exits); a second signal interrupts at once."""

from __future__ import annotations

import signal

from tqdm import tqdm


class StopFlag:
    """SIGINT/SIGTERM set a flag; the loop checkpoints and exits after the current iteration.
    A second signal interrupts at once (the last checkpoint is still intact)."""

    def __init__(self) -> None:
        self.stop = False
        self._old = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread (e.g. a joblib worker thread)
                pass
        return self

    def _handle(self, signum, frame):
        if self.stop:
            raise KeyboardInterrupt
        self.stop = True
        tqdm.write(f"signal {signum}: checkpointing after this iteration (again to abort)")

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)
