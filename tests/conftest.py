"""Shared fixtures."""

from __future__ import annotations

import pytest
import torch


@pytest.fixture(scope="module")
def one_torch_thread():
    """One torch thread, as the trainer uses: two collapse when the other core is busy (rl/config.py)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture()
def procs(tmp_path):
    """Node processes of a test (tests/ros_helpers.py), all stopped when it ends."""
    from ros_helpers import Processes

    ps = Processes(tmp_path)
    yield ps
    ps.stop_all()
