"""Fixtures of the bridge tests (helpers live in bridge_helpers.py: a module named
conftest would collide with other test folders' conftest on sys.path)."""
import pytest

from bridge_helpers import make_bridge  # noqa: F401


@pytest.fixture
def px4():
    return make_bridge("px4")


@pytest.fixture
def ardupilot():
    return make_bridge("ardupilot")
