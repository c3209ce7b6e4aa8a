"""Hydra-configured PPO training from TorchRL parts; see :mod:`.builders` and :mod:`.trainer`."""

from __future__ import annotations

import json
from pathlib import Path

from ..checks import ConfigError


def run(cfg, run_dir: str | Path) -> dict:
    """Train with the composed config ``cfg`` into ``run_dir``; writes ``metrics.json``. The
    directory is checked, locked and vetted first (:func:`.run_dir.prepare`)."""
    from ..outputs import write_atomic
    from .run_dir import prepare
    from .trainer import Trainer

    lock = prepare(cfg, run_dir)
    try:
        trainer = Trainer(cfg, run_dir)  # checks the whole config first (schema.validate_config)
        metrics = trainer.fit()
        out = {"frames": trainer.frames, "iterations": trainer.iteration, **metrics}
        from ..evaluation.metrics import json_safe

        write_atomic(Path(run_dir) / "metrics.json", json.dumps(json_safe(out), indent=2))
    finally:
        lock.release()
    return out


def main_entry(cfg, run_dir: str | Path, prog: str = "train.py") -> tuple[int, dict]:
    """What ``train.py`` does with a composed config: :func:`run`, with every configuration,
    checkpoint or output-directory error printed as one line ``<prog>: error: ...`` on stderr;
    returns the exit code (0, 2 for bad input, 130 when a signal interrupted it at once, e.g. a
    second Ctrl-C, or the first while the demonstrations' bound is computed) and the metrics."""
    import sys

    from ..outputs import OutputError
    from ..policies.checkpoint import CheckpointError

    try:
        return 0, run(cfg, run_dir)
    except (ConfigError, CheckpointError, OutputError) as err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        return 2, {}
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; the last checkpoint, if any, is intact", file=sys.stderr)
        return 130, {}


__all__ = ["main_entry", "run"]
