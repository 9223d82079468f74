"""Three agents on ArduCopter SITL: the reference flight (flight.py), checked by the
autopilots' own telemetry."""
import pytest

import checks
from reference import flown


@pytest.fixture(scope="module")
def rec(tmp_path_factory):
    return flown("ardupilot", tmp_path_factory.mktemp("arducopter"))


@pytest.mark.parametrize("check", checks.ALL, ids=lambda c: c.__name__)
def test_arducopter_sitl(rec, check):
    check(rec)
