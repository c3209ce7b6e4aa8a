"""Session-wide test setup.

One intra-op thread: the plant's tensors are tiny (batches of a few aircraft), so thread fan-out
only adds synchronisation, and on the shared two-core test machine more threads make the suite
10-800x slower. Set at import, so module-level tensors built during collection obey it too.
"""

from __future__ import annotations

import pytest
import torch

torch.set_num_threads(1)


@pytest.fixture(autouse=True, scope="session")
def single_intra_op_thread():
    """Pin one thread for the whole session (a test or plugin may have changed it since import)."""
    torch.set_num_threads(1)
    yield
