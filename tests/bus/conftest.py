"""Fixtures of the bus tests."""
from __future__ import annotations

import pytest

from _bus_helpers import open_mesh


@pytest.fixture(scope="module")
def mesh3():
    """Three meshed peer sessions in this process (shared by a module's tests;
    each test uses its own swarm name so traffic does not mix)."""
    sessions = open_mesh(3)
    yield sessions
    for s in sessions:
        s.close()
