"""Experiment loggers through TorchRL: TensorBoard (default), CSV, or none."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np

from ..checks import require


def flat_config(node, prefix: str = "") -> dict:
    """A nested config (dict or OmegaConf) as ``{"algo.lr": 3e-4, "net.hidden": "[256, 128]",
    ...}``: the scalars of every group, lists as strings, ``hydra`` left out."""
    try:
        from omegaconf import OmegaConf

        if OmegaConf.is_config(node):
            node = OmegaConf.to_container(node, resolve=True)
    except ImportError:  # pragma: no cover
        pass
    out: dict = {}
    for k, v in dict(node).items():
        key = f"{prefix}{k}"
        if k == "hydra":
            continue
        if isinstance(v, dict):
            out.update(flat_config(v, key + "."))
        elif v is None or isinstance(v, (list, tuple)):
            out[key] = str(v)
        else:
            out[key] = v
    return out


def objective(metrics: dict) -> float:
    """The number ``train.py`` returns (what a sweep minimises): with validation on, minus the
    validation score (the mean log median altitude lost of its departures and spins, ln ft,
    less ``eval.validation.smoothness``'s penalty on chatter), plus 10 per unit of validation
    failure rate; without it, the seed spin's altitude lost in ft, 1e6 if that evaluation did
    not recover. Lower is better either way."""
    score = metrics.get("validation_score")
    if score is not None and np.isfinite(score):
        return float(-score + 10.0 * (1.0 - metrics.get("validation_success_rate", 0.0)))
    if metrics.get("recovered"):
        return float(metrics["altitude_lost_ft"])
    return 1e6


LoggerName = Literal["tensorboard", "csv", "none"]
LOGGERS: tuple[str, ...] = ("tensorboard", "csv", "none")


class RunLogger:
    """Scalars and images to a TorchRL logger; a no-op for ``backend="none"``."""

    def __init__(self, backend: LoggerName, run_dir: str | Path) -> None:
        require(
            backend in LOGGERS, f"unknown logger {backend!r}; choose one of {', '.join(LOGGERS)}"
        )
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
        self._logger.experiment.add_image(tag, img[..., :3], global_step=step, dataformats="HWC")

    def hparams(self, params: dict, metrics: dict[str, float]) -> None:
        """One TensorBoard HParams summary for the run (its config and final metrics), so a
        sweep is compared in TensorBoard's HParams tab; a no-op for the other backends."""
        if self.backend != "tensorboard":
            return
        clean = {
            k: (v if isinstance(v, (int, float, str, bool)) else str(v)) for k, v in params.items()
        }
        finite = {
            k: float(v)
            for k, v in metrics.items()
            if isinstance(v, (int, float)) and np.isfinite(v)
        }
        # The summary goes into the run's own event file (SummaryWriter.add_hparams would open
        # a second writer and file in the same directory).
        from torch.utils.tensorboard.summary import hparams as hparams_summary

        writer = self._logger.experiment
        for summary in hparams_summary(clean, finite):
            writer.file_writer.add_summary(summary)
        for k, v in finite.items():
            writer.add_scalar(k, v)

    def close(self) -> None:
        if self.backend == "tensorboard":
            self._logger.experiment.flush()
            self._logger.experiment.close()
