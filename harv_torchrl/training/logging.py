"""Experiment loggers through TorchRL: TensorBoard (default), CSV, or none."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np

from .errors import require


def json_safe(row: dict) -> dict:
    """``row`` with non-finite floats as ``None`` (JSON has no NaN or infinity)."""
    return {k: None if isinstance(v, float) and not np.isfinite(v) else v
            for k, v in row.items()}


LoggerName = Literal["tensorboard", "csv", "none"]
LOGGERS: tuple[str, ...] = ("tensorboard", "csv", "none")


class RunLogger:
    """Scalars and images to a TorchRL logger; a no-op for ``backend="none"``."""

    def __init__(self, backend: LoggerName, run_dir: str | Path) -> None:
        require(backend in LOGGERS, f"unknown logger {backend!r}; choose one of "
                                    f"{', '.join(LOGGERS)}")
        self.backend = backend
        self._logger = None
        if backend == "tensorboard":
            from torchrl.record.loggers import TensorboardLogger

            self._logger = TensorboardLogger(exp_name="tb", log_dir=str(run_dir))
        elif backend == "csv":
            from torchrl.record.loggers import CSVLogger

            self._logger = CSVLogger(exp_name="csv", log_dir=str(run_dir))

    def scalars(self, values: dict[str, float], step: int) -> None:
        if self._logger is None:
            return
        for k, v in values.items():
            self._logger.log_scalar(k, float(v), step=step)

    def image(self, tag: str, png_path: str | Path, step: int) -> None:
        """Log a PNG file (TensorBoard only; the CSV logger keeps the file path alone)."""
        if self.backend != "tensorboard":
            return
        import matplotlib.image as mpimg

        img = mpimg.imread(str(png_path))
        if img.dtype != np.uint8:
            img = (img * 255).astype(np.uint8)
        self._logger.experiment.add_image(tag, img[..., :3], global_step=step,
                                          dataformats="HWC")

    def hparams(self, cfg) -> None:
        if self._logger is not None:
            self._logger.log_hparams(cfg)

    def close(self) -> None:
        if self.backend == "tensorboard":
            self._logger.experiment.flush()
            self._logger.experiment.close()
