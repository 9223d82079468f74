"""The standalone monitor's report (``Monitor.finish``: summary.json and report.md of what
it observed), from recorded samples given to its own recorder; a real Zenoh session, no
agent. A monitor starts before it hears the vehicles: its first samples are empty (or
partial), which is not knowing the graph, not a disconnection. The verdict is pinned from
both sides: connected throughout with an empty start, not connected where a link really
went beyond Delta and came back."""
import json

import numpy as np
import pytest

from swarmctl import config
from swarmctl.bus.session import free_tcp_port, local_peer_spec, open_session
from swarmctl.monitor.health import VehicleSample
from swarmctl.monitor.service import Monitor, MonitorOptions

TRIANGLE = {1: np.array([0.0, 0.0, 30.0]), 2: np.array([40.0, 0.0, 30.0]),
            3: np.array([20.0, 34.64, 30.0])}


@pytest.fixture
def monitor(tmp_path):
    cfg = config.load("configs/paper-6dof.yaml", overrides=["obstacles=[]", "swarm.name=monrep"])
    session = open_session(local_peer_spec(free_tcp_port()))
    mon = Monitor(cfg, session, MonitorOptions(out_dir=tmp_path, record_hz=10.0))
    yield mon
    session.close()


def _fly(mon, away_m=None):
    """0.0 s: nothing heard; 0.1 s: vehicles 1 and 2 only; from 0.2 s all three, 40 m
    apart (lambda2 of K3 = 3); with ``away_m`` vehicle 3 is that far north of its place
    from 1.0 to 1.4 s (beyond Delta = 50 m of both)."""
    for k in range(31):
        t = 0.1 * k
        ids = [] if k == 0 else [1, 2] if k == 1 else [1, 2, 3]
        vs = []
        for vid in ids:
            p = TRIANGLE[vid].copy()
            if vid == 3 and away_m is not None and 1.0 <= t <= 1.4 + 1e-9:
                p[1] += away_m
            vs.append(VehicleSample(vid, tuple(p)))
        mon.recorder.sample(t, vs, [])
    mon.finish(3.0, "test")
    out = mon.out
    return json.loads((out / "summary.json").read_text()), (out / "report.md").read_text()


def test_samples_before_every_vehicle_is_heard_are_no_disconnection(monitor):
    summary, report = _fly(monitor)
    c = summary["connectivity"]
    assert c["connected_throughout"] is True and c["lost_edges"] == []
    assert c["lambda2_min"] == pytest.approx(3.0) and c["t_lambda2_min_s"] >= 0.2
    assert report.splitlines()[0].startswith("# swarmctl monitor report — ")
    assert "swarmctl run report" not in report


def test_a_link_beyond_delta_is_a_disconnection_where_it_happened(monitor):
    summary, report = _fly(monitor, away_m=40.0)
    c = summary["connectivity"]
    assert c["connected_throughout"] is False
    assert c["lambda2_min"] == pytest.approx(0.0, abs=1e-9)
    assert 1.0 - 1e-6 <= c["t_lambda2_min_s"] <= 1.4 + 1e-6     # not at t = 0
    assert c["lambda2_final"] == pytest.approx(3.0)
    assert "**no**" in report
