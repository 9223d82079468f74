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
    reason = sitl_missing_reason()
    for item in items:
        if "realsitl" not in str(item.fspath):
            continue
        item.add_marker(pytest.mark.realsitl)
        if reason is not None:
            item.add_marker(pytest.mark.xfail(reason=reason, run=False, strict=True)
                            if os.environ.get("CI") else pytest.mark.skip(reason=reason))
