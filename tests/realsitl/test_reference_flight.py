"""Three agents on each real autopilot, PX4 SITL (SIH quadrotor) and ArduCopter SITL: the
reference flight (flight.py), checked by the autopilots' own telemetry (checks.py)."""
import pytest

import checks
from reference import flown


@pytest.fixture(scope="module", params=["px4", "ardupilot"])
def rec(request, tmp_path_factory):
    return flown(request.param, tmp_path_factory.mktemp(request.param))


@pytest.mark.parametrize("check", checks.ALL, ids=lambda c: c.__name__)
def test_reference_flight(rec, check):
    check(rec)
