"""Fixtures of the env contracts.

Reset mode ``spin`` draws handovers from a bank built by simulating the paper's 30 s pro-spin hold
(about 20-40 s of CPU the first time, then cached on disk under ``$HARV_CACHE_DIR`` or
``~/.cache/harv_torchrl`` and in-process). Every spin-mode env of the suite uses the same small
bank, so the hold is integrated at most once per machine.
"""

from __future__ import annotations

import pytest

from harv_torchrl.envs import HarvSpinEnv

from ._states import BANK_SIZE


@pytest.fixture(scope="session")
def spin_env_factory():
    """``make(num_envs, **kwargs) -> HarvSpinEnv`` in reset mode ``spin`` on the shared bank."""

    def make(num_envs: int = 1, **kwargs) -> HarvSpinEnv:
        return HarvSpinEnv(num_envs=num_envs, reset_mode="spin", bank_size=BANK_SIZE, **kwargs)

    make(1, seed=0)  # builds (or loads) the bank once for the session
    return make
