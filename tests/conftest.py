"""Session-wide test setup.

One intra-op thread: the plant's tensors are tiny (batches of a few aircraft), so thread fan-out
only adds synchronisation, and on the shared two-core test machine more threads make the suite
10-800x slower. Set at import, so module-level tensors built during collection obey it too.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

torch.set_num_threads(1)


TESTS = Path(__file__).resolve().parent


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_setupnodes(config, specs):
    """As pytest-xdist starts its workers, the controller starts tests/training's tiny run in
    the background (``training.conftest.tiny_run``) when the run's paths hold those tests: the
    workers then read it instead of one training it while the other waits."""
    if not any(_holds_training(arg) for arg in config.args):
        return
    try:
        from training.conftest import start_tiny_run
    except ImportError:  # an import mode that does not put tests/ on sys.path: each worker
        return  # trains its own
    config._tiny_run = start_tiny_run(config._tmp_path_factory.getbasetemp())


def _holds_training(arg: str) -> bool:
    path = Path(arg.split("::")[0]).resolve()
    training = TESTS / "training"
    return path in (training, *training.parents) or training in path.parents


def pytest_unconfigure(config):
    proc = getattr(config, "_tiny_run", None)
    if proc is not None:
        from training.conftest import stop_tiny_run

        stop_tiny_run(proc)


@pytest.fixture(autouse=True, scope="session")
def single_intra_op_thread():
    """Pin one thread for the whole session (a test or plugin may have changed it since import)."""
    torch.set_num_threads(1)
    yield


@pytest.fixture
def tiny_policy_dir(tmp_path):
    """A run directory holding a freshly initialised, untrained 8x8 actor exported as
    ``policy.pt`` (+ ``config.yaml``), for tests that need an ``rl=<path>`` controller."""
    from harv_torchrl.envs import HarvSpinEnv
    from harv_torchrl.policies.networks import make_actor_critic
    from harv_torchrl.policies.policy_io import export_policy

    net = {"hidden": [8, 8], "activation": "tanh"}
    env = HarvSpinEnv(num_envs=1, reset_mode="upset", seed=0)
    actor, _ = make_actor_critic(net, env, obs_key="observation_norm")
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    export_policy(run_dir, actor, env, "net:\n  hidden: [8, 8]\n", net, {}, 0)
    return run_dir
