"""Three agents on PX4 SITL (SIH quadrotor): the reference flight (flight.py), checked by
the autopilots' own telemetry."""
import pytest

import checks
from reference import flown


@pytest.fixture(scope="module")
def rec(tmp_path_factory):
    return flown("px4", tmp_path_factory.mktemp("px4"))


@pytest.mark.parametrize("check", checks.ALL, ids=lambda c: c.__name__)
def test_px4_sih(rec, check):
    check(rec)
