"""harv_torchrl: F/A-18 HARV loss-of-control (spin) recovery with PyTorch and TorchRL.

Layers, bottom up; a module imports only from its own layer and those below it:

- :mod:`harv_torchrl.checks`, :mod:`harv_torchrl.outputs` -- config checks, safe output files.
- :mod:`harv_torchrl.dynamics`, :mod:`harv_torchrl.xp` -- the batched, differentiable plant
  (pure functions); the array namespaces (torch tensors, one aircraft's floats) that the task's
  formulas are written over once.
- :mod:`harv_torchrl.transforms`, :mod:`harv_torchrl.envs` -- reward transforms; the TorchRL
  environment and its Gymnasium twin.
- :mod:`harv_torchrl.analysis` -- trim, spin equilibria and linearization by autograd.
- :mod:`harv_torchrl.policies` -- the policy networks and their files (``policy.pt``,
  checkpoints).
- :mod:`harv_torchrl.controllers` -- every recovery controller, the trained policy among them.
- :mod:`harv_torchrl.scenario`, :mod:`harv_torchrl.plotting` -- the paper's seed spin scenario,
  simulated open loop with any controller, and its figures.
- :mod:`harv_torchrl.evaluation` -- the benchmark, its metrics and reports.
- :mod:`harv_torchrl.training` -- PPO (and APG) training, configured by Hydra.
- :mod:`harv_torchrl.cli`, :mod:`harv_torchrl.bench` -- the ``harv`` command, the benchmarks.
"""

from __future__ import annotations

from pathlib import Path

__version__ = "0.1.0"


def find_conf(package: Path | None = None) -> Path:
    """The Hydra configuration directory (``config.yaml`` and its groups) for the package at
    ``package`` (default: this one).

    One tree, ``conf/`` at the top of the repository. From a clone (an editable install, or
    ``python train.py`` beside it) that is ``<package>/../conf``, recognised by the
    ``pyproject.toml`` beside it; a wheel has no clone around it and carries the same files as
    ``<package>/conf`` (``pyproject.toml`` maps ``conf/`` there at build time). Neither: the
    wheel's path, which Hydra reports as missing.
    """
    package = Path(__file__).resolve().parent if package is None else Path(package)
    clone = package.parent / "conf"
    if (clone / "config.yaml").is_file() and (package.parent / "pyproject.toml").is_file():
        return clone
    return package / "conf"


#: The Hydra configuration that ``train.py``, ``harv`` and the benchmarks compose
#: (:func:`find_conf`).
CONF_DIR = find_conf()


def _register_gymnasium() -> None:
    try:
        import gymnasium
    except ImportError:  # the Gymnasium twin is optional
        return
    if "harv_torchrl/HarvSpin-v0" not in gymnasium.registry:
        gymnasium.register(
            id="harv_torchrl/HarvSpin-v0", entry_point="harv_torchrl.envs.gym_env:HarvSpinGymEnv"
        )


_register_gymnasium()


def _short_name(text: str, limit: int = 200) -> str:
    """``text`` if it is at most ``limit`` characters, else its head and a hash: a sweep's
    ``override_dirname`` with many overrides would exceed the 255-byte file-name limit."""
    text = str(text)
    if len(text) <= limit:
        return text
    import hashlib

    return f"{text[: limit - 9]}_{hashlib.sha1(text.encode()).hexdigest()[:8]}"


def _register_resolvers() -> None:
    try:
        from omegaconf import OmegaConf
    except ImportError:  # pragma: no cover
        return
    if not OmegaConf.has_resolver("harv_short"):
        OmegaConf.register_new_resolver("harv_short", _short_name)


_register_resolvers()
