"""Three agents on ArduCopter SITL in its own wind (SIM_WIND_SPD 8 from the west,
SIM_WIND_TURB 2): the disturbance observer and the centroid anchor hold the formation
where it was put (docs/paper-mapping.md item 32), by the autopilots' own positions. The
autopilots' altitude fence is on (FENCE_ALT_MAX 39 m, report only) and the formation flies
in its altitude band, 25-35 m above home: an upward escape stays under the fence, the
ceiling each agent read from its autopilot (items 33-34)."""
import pytest

from checks import _step
from flight import D_IJ_M
from reference import FENCE_M, flown_in_wind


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


def test_the_autopilots_fence_is_the_ceiling_status_says_so(rec):
    """FENCE_ALT_MAX = 39 m (FENCE_ENABLE 1, FENCE_TYPE 1), below the config's
    mission.max_height_m = 60 m: every agent flies under the fence and says where it came
    from."""
    c = _step(rec, "ceiling", rec.ceiling)
    assert {v: (s["max_height_m"], s["ceiling_source"]) for v, s in c["status"].items()} == \
        {v: (FENCE_M, "FENCE_ALT_MAX") for v in (1, 2, 3)}, c["status"]


def test_an_upward_escape_stays_under_the_fence_and_the_band_is_back_in_30s(rec):
    """An operator obstacle at 12 m/s aimed at the highest vehicle, 2 m below its altitude
    (the 12 and 25 m/s passes that lifted the formation 20 m on this autopilot): it comes
    within d_o = 15 m and beyond delta_o = 5 m, the vehicle climbs toward the ceiling and
    out of the band, no vehicle comes above the fence by the autopilots' own heights, and
    the formation is back in its band within 30 s."""
    c = _step(rec, "ceiling", rec.ceiling)
    assert 5.0 < c["closest_m"] < 15.0, c
    top = c["top"]
    assert c["highest_m"][top] - c["before_m"][top] > 1.0, c
    assert max(c["highest_m"].values()) < FENCE_M, c
    assert c["back_in_band_s"] <= 30.0 and c["watched_s"] - c["back_in_band_s"] >= 10.0, c
