"""Train a PPO spin-recovery policy: ``python train.py reward=pbrs net=256x128``.

Configuration: ``conf/`` beside this file (Hydra; an installed wheel carries the same files,
:func:`harv_torchrl.find_conf`). Sweeps: ``python train.py -m net=64x64,256x128 seed=0,1,2``, or
a search: ``python train.py -m hydra/sweeper=optuna +sweep=ppo`` (``conf/sweep/``).
The builders live in ``harv_torchrl.training``; this file is only the entry point.
"""

from __future__ import annotations

import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from harv_torchrl import CONF_DIR
from harv_torchrl.training import main_entry
from harv_torchrl.training.logging import objective
from harv_torchrl.training.overrides import check_composition, preprocess
from harv_torchrl.training.run_dir import preflight

CONF = CONF_DIR


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> float:
    code, metrics = main_entry(cfg, HydraConfig.get().runtime.output_dir)
    if code:
        sys.exit(code)
    return objective(metrics)  # what a sweep minimises (docs/training.md)


if __name__ == "__main__":
    try:
        sys.argv[1:] = preprocess(sys.argv[1:], CONF)
        check_composition(sys.argv[1:], CONF)  # misspelt keys and options, before Hydra runs
        _lock = preflight(sys.argv[1:], CONF)  # the run dir, before Hydra writes into it
    except ValueError as err:
        print(f"train.py: error: {err}", file=sys.stderr)
        sys.exit(2)
    main()
