"""tests/models run their small convolutions and grid_sample calls on one thread: on a shared 2-core machine
that is several times faster than two contending threads."""
from __future__ import annotations

import pytest
import torch


@pytest.fixture(autouse=True)
def one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
