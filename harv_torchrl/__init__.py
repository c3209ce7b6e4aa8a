"""harv_torchrl: F/A-18 HARV loss-of-control (spin) recovery with PyTorch and TorchRL.

Layers, bottom up:

- :mod:`harv_torchrl.dynamics` -- the batched, differentiable plant (pure functions).
- :mod:`harv_torchrl.analysis` -- trim, spin equilibria and linearization by autograd.
- :mod:`harv_torchrl.scenario` -- the paper's seed spin scenario, simulated open loop.
"""

from __future__ import annotations

__version__ = "0.1.0"


def _register_gymnasium() -> None:
    try:
        import gymnasium
    except ImportError:  # the Gymnasium twin is optional
        return
    if "harv_torchrl/HarvSpin-v0" not in gymnasium.registry:
        gymnasium.register(id="harv_torchrl/HarvSpin-v0",
                           entry_point="harv_torchrl.envs.gym_env:HarvSpinGymEnv")


_register_gymnasium()
