"""Three agents on each real autopilot, PX4 SITL (SIH quadrotor) and ArduCopter SITL: the
reference flight (flight.py), checked by the autopilots' own telemetry (checks.py)."""
import os

import pytest

import checks
from reference import flown

# the autopilots' speed-up (PX4_SIM_SPEED_FACTOR, ArduCopter --speedup; the agents follow
# vehicle time): CI flies 1 (docs/testing.md says which others were checked)
SPEED = float(os.environ.get("SWARMCTL_SITL_SPEED", "1"))


@pytest.fixture(scope="module", params=["px4", "ardupilot"])
def rec(request, tmp_path_factory):
    return flown(request.param, tmp_path_factory.mktemp(request.param), speed=SPEED)


@pytest.mark.parametrize("check", checks.ALL, ids=lambda c: c.__name__)
def test_reference_flight(rec, check):
    check(rec)
