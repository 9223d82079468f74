"""The monitor's health line in a mixed fleet: link margins and lost links are measured
against each pair's Delta_ij = min(Delta_i, Delta_j), not the one geometry Delta."""
from swarmctl import config
from swarmctl import monitor as mon
from swarmctl.monitor.health import alerts, limits_from_config, margins

MIXED = "configs/mixed-fleet.yaml"


def _line(p4, p2=(45.0, 0.0, 0.0)):
    cfg = config.load(MIXED)
    lim = limits_from_config(cfg)
    vs = [mon.VehicleSample(1, (0.0, 0.0, 0.0)), mon.VehicleSample(2, p2),
          mon.VehicleSample(3, (22.5, 38.0, 0.0)), mon.VehicleSample(4, p4),
          mon.VehicleSample(5, (65.0, 20.0, 0.0))]
    return mon.health_line(1.0, vs, [], lim), lim


def test_the_short_pair_is_lost_beyond_its_own_delta():
    """1-4 at 36 m: within the fleet's 50 m, beyond their 35 m: lost, and the link margin
    is against 35 m."""
    line, lim = _line((-36.0, 0.0, 0.0))
    assert line.lost_links == ((1, 4),)
    assert line.max_link == (1, 4) and line.max_link_comm_m == 35.0
    assert margins(line, lim).link < 0
    texts = [a.text for a in alerts(line, lim)]
    assert any("linked pair 1-4" in t and "of Delta = 35 m" in t for t in texts), texts


def test_the_tightest_link_is_the_one_nearest_its_own_delta():
    """1-4 at 33 m (6% below its 35 m) is closer to breaking than 1-2 at 45 m (10% below its
    50 m), although 1-2 is longer: the health line names 1-4 and alerts on it."""
    line, lim = _line((-33.0, 0.0, 0.0))
    assert line.lost_links == ()
    assert line.max_link == (1, 4) and abs(line.max_link_m - 33.0) < 1e-9
    assert abs(margins(line, lim).link - 2.0 / 35.0) < 1e-9
    assert "link" in {a.key for a in alerts(line, lim)}
