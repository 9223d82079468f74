"""Three agents on ArduCopter SITL in its own wind (SIM_WIND_SPD 8 from the west,
SIM_WIND_TURB 2): the disturbance observer and the centroid anchor hold the formation
where it was put (docs/paper-mapping.md item 32), by the autopilots' own positions."""
import pytest

from checks import _step
from flight import D_IJ_M
from reference import flown_in_wind


@pytest.fixture(scope="module")
def rec(tmp_path_factory):
    return flown_in_wind(tmp_path_factory.mktemp("arducopter-wind"))


def test_formation_error_within_half_a_metre_in_the_wind(rec):
    pairs = _step(rec, "formation", rec.formation_pairs_m)
    assert all(abs(d - D_IJ_M) <= 0.5 for d in pairs.values()), pairs


def test_the_formation_at_rest_stays_within_1m_of_where_it_was_put_over_60s(rec):
    """8 m/s of wind blew the paper's formation 1.1 km downwind in five minutes."""
    drift = _step(rec, "drift", rec.drift_60s_m)
    assert drift <= 1.0, (drift, rec.pairs_during_m)


def test_pairs_stay_between_delta_and_delta_in_the_gusts(rec):
    lo, hi = _step(rec, "drift", rec.pairs_during_m)
    assert 5.0 < lo and hi < 50.0, (lo, hi)


def test_goto_arrives_within_3m_in_the_wind(rec):
    g = _step(rec, "goto", rec.goto)
    assert g["error_m"] <= 3.0, g


def test_stop_lands_everyone_in_the_wind(rec):
    st = _step(rec, "stop", rec.stop)
    assert st["closest_pair_m"] > 5.0 and all(abs(h) < 1.0 for h in st["rel_alt_m"].values()), st
