"""Hydra-configured PPO training from TorchRL parts; see :mod:`.builders` and :mod:`.trainer`."""

from __future__ import annotations

import json
from pathlib import Path

from .errors import ConfigError


def run(cfg, run_dir: str | Path) -> dict:
    """Train with the composed config ``cfg`` into ``run_dir``; writes ``metrics.json``."""
    from .trainer import Trainer

    trainer = Trainer(cfg, run_dir)
    metrics = trainer.fit()
    out = {"frames": trainer.frames, "iterations": trainer.iteration, **metrics}
    (Path(run_dir) / "metrics.json").write_text(json.dumps(out, indent=2))
    return out


__all__ = ["ConfigError", "run"]
