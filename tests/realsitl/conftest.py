"""The real-autopilot tier: PX4 SIH and ArduCopter SITL from ``../shared/sitl`` flown by
three ``swarmctl agent`` processes each (tests/realsitl/flight.py). It skips, saying why,
only where that directory is absent; in CI (``CI=1``) a missing SITL fails instead."""
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from harness import sitl_missing_reason  # noqa: E402


def pytest_collection_modifyitems(config, items):
    for item in items:
        if "realsitl" in str(item.fspath):
            item.add_marker(pytest.mark.realsitl)


@pytest.fixture(autouse=True, scope="module")
def _real_autopilots_present():
    reason = sitl_missing_reason()
    if reason is not None:
        if os.environ.get("CI"):
            pytest.fail(reason + " (CI flies the real autopilots)")
        pytest.skip(reason)
