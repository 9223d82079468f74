"""The live page draws the mission: the route of the virtual leader r(t), r(t) now and the
formation's centroid, as a person sees them in Debian's headless Chromium.

The page is served in this process (``web.server.LiveServer`` on a loopback port) with
snapshots of ``live_snapshot`` carrying what ``swarmctl monitor`` sends: the route's
polyline (``Route.points_enu_m``) and the mission sample (``monitor.mission.mission_view``:
r(t), progress, centroid, tracking error) of three vehicles flying off their route. The
rendered DOM is compared with independent geometry: the drawn polyline has one vertex per
route point, in the same screen projection as the vehicles (the vertex of the route's
start and the vehicle placed there coincide on screen), the reference marker sits on the
drawn route where r(t) is, the centroid dot at the vehicles' mean, and the panel shows the
route flown and the tracking error of the snapshot.
"""
from __future__ import annotations


import numpy as np
import pytest

from swarmctl.control.reference import Route
from swarmctl.monitor import Limits, VehicleSample
from swarmctl.monitor.mission import mission_view
from swarmctl.web.snapshot import live_snapshot

from .chromium import Browser
from .live_server import ServedSnapshot

pytestmark = [pytest.mark.integration]
LIM = Limits(5.0, 50.0, 5.0, 0.1, 15.0, frozenset({(1, 2), (2, 3), (1, 3)}))
ROUTE = Route((0.0, 0.0, 30.0), ((120.0, 0.0, 30.0), (120.0, 90.0, 30.0)), 6.0, 0.0, False, 1.6)
T_S = 30.0                                    # on the first leg's cruise


def _snapshot() -> dict:
    r = ROUTE.state(T_S)[0]
    offsets = [(-10.0, -6.0, 0.0), (10.0, -6.0, 0.2), (3.0, 15.0, -0.1)]   # centroid off r
    vs = [VehicleSample(k + 1, tuple(r + np.array(o)), heard=frozenset({1, 2, 3}) - {k + 1})
          for k, o in enumerate(offsets)]
    vs.append(VehicleSample(4, tuple(ROUTE.start_enu_m), heard=frozenset()))   # at the start
    ms = mission_view(ROUTE, T_S, vs[:3], level=True, source="route")
    pts = ROUTE.points_enu_m().round(2).tolist()
    return live_snapshot(t_s=T_S, vehicles=vs, limits=LIM, mission=ms.as_dict(),
                         routes=[{"id": "reference", "points_enu_m": pts, "loop": False}],
                         swarm="mission-page")


DRAWN = """(() => {
  const pl = document.querySelector('polyline[data-route="reference"]');
  const rm = document.getElementById('reference-marker');
  if (!pl || !rm || !pl.getAttribute('points')) return null;
  const pts = pl.getAttribute('points').trim().split(/\\s+/).map(p => p.split(',').map(Number));
  const g4 = document.querySelector('g[data-vehicle-id="4"]').getAttribute('transform');
  const t4 = g4.match(/translate\\(([-\\d.]+),([-\\d.]+)\\)/).slice(1).map(Number);
  const cm = document.getElementById('centroid-marker');
  const v = (id) => document.querySelector(`g[data-vehicle-id="${id}"]`).getAttribute('transform')
      .match(/translate\\(([-\\d.]+),([-\\d.]+)\\)/).slice(1).map(Number);
  const box = rm.getBoundingClientRect();
  return {points: pts, start_vehicle: t4, ref: [Number(rm.getAttribute('cx')), Number(rm.getAttribute('cy'))],
          ref_visible: document.getElementById('mission-marks').getAttribute('visibility'),
          ref_box: [box.width, box.height],
          centroid: [Number(cm.getAttribute('cx')), Number(cm.getAttribute('cy'))],
          vehicles: [v(1), v(2), v(3)],
          text: document.getElementById('mission').textContent,
          row_hidden: document.getElementById('mission-row').hidden,
          error: document.getElementById('mission').dataset.value};
})()"""


def _dist_to_polyline(q, pts) -> float:
    q, best = np.asarray(q, float), np.inf
    for a, b in zip(pts[:-1], pts[1:]):
        a, b = np.asarray(a, float), np.asarray(b, float)
        t = np.clip((q - a) @ (b - a) / max((b - a) @ (b - a), 1e-12), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(q - (a + t * (b - a)))))
    return best


def test_live_page_draws_the_route_the_reference_and_the_centroid(tmp_path):
    snap = _snapshot()
    srv = ServedSnapshot(_snapshot)
    try:
        with Browser(srv.srv.url) as b:
            dom = b.wait_for(DRAWN, timeout_s=30)
            b.screenshot(tmp_path / "mission.png")
    finally:
        srv.close()
    route_pts = snap["targets"]["routes"][0]["points_enu_m"]
    assert len(dom["points"]) == len(route_pts) > 10, dom
    # the same projection as the vehicles: the route starts where vehicle 4 is drawn
    assert np.allclose(dom["points"][0], dom["start_vehicle"], atol=0.15), dom
    # the reference marker is drawn, on the drawn route (r(t) lies on the route)
    assert dom["ref_visible"] == "visible" and min(dom["ref_box"]) > 4, dom
    assert _dist_to_polyline(dom["ref"], dom["points"]) < 0.5, dom
    # the centroid dot at the mean of the three vehicles' drawn positions, off the marker
    assert np.allclose(dom["centroid"], np.mean(dom["vehicles"], axis=0), atol=0.3), dom
    assert np.linalg.norm(np.subtract(dom["centroid"], dom["ref"])) > 5, dom
    m = snap["mission"]
    assert not dom["row_hidden"] and abs(float(dom["error"]) - m["tracking_error_m"]) < 1e-9
    assert f"{m['progress_m']:.0f} / {m['length_m']:.0f} m" in dom["text"], dom["text"]
