"""The live page shows the airspace margins, as a person sees them in Debian's headless
Chromium: the lowest vehicle against the floor (mission.min_height_m above home) and the
vehicle nearest its own ceiling. That ceiling is each vehicle's: the config's
mission.max_height_m, or its autopilot's altitude fence where that is lower (the one its
safety layer keeps). Vehicle 2's fence at 32 m puts it, at 29.5 m, within the alert
fraction (8 % of 32 m) though vehicle 1 flies higher under the config's 39 m.

The page is served in this process (``web.server.LiveServer`` on a loopback port) with one
``live_snapshot``; the rendered DOM is compared with the snapshot's numbers."""
from __future__ import annotations

import pytest

from swarmctl.monitor import Limits, VehicleSample
from swarmctl.web.snapshot import live_snapshot

from .chromium import Browser
from .live_server import ServedSnapshot

pytestmark = [pytest.mark.integration]
EDGES = frozenset({(1, 2), (2, 3), (1, 3)})
BANDED = Limits(5.0, 50.0, 5.0, 0.1, 15.0, EDGES, min_height_m=2.0, max_height_m=39.0)
UNBOUNDED = Limits(5.0, 50.0, 5.0, 0.1, 15.0, EDGES)


def _vehicles():
    heard = frozenset({1, 2, 3})
    return [VehicleSample(1, (0.0, 0.0, 30.0), heard=heard - {1}, height_above_home_m=30.0),
            VehicleSample(2, (40.0, 0.0, 29.5), heard=heard - {2}, height_above_home_m=29.5,
                          max_height_m=32.0, ceiling_source="FENCE_ALT_MAX"),
            VehicleSample(3, (20.0, 34.64, 2.5), heard=heard - {3}, height_above_home_m=2.5)]


READ = """(() => {
  const e = (id) => document.getElementById(id);
  if (e('snapshot-t').dataset.value === undefined || e('snapshot-t').dataset.value === '')
    return null;
  const m = (id) => ({hidden: e(id + '-row').hidden, text: e(id).textContent,
                      value: e(id).dataset.value, margin: e(id).dataset.margin,
                      alarm: e(id).dataset.alarm});
  return {floor: m('floor'), ceiling: m('ceiling')};
})()"""


def _page(limits):
    srv = ServedSnapshot(lambda: live_snapshot(t_s=10.0, vehicles=_vehicles(), limits=limits,
                                               obstacles=[], swarm="airspace-page"))
    try:
        with Browser(srv.srv.url) as b:
            return b.wait_for(READ, timeout_s=30)
    finally:
        srv.close()


def test_the_page_shows_the_floor_and_each_vehicles_own_ceiling():
    dom = _page(BANDED)
    floor, ceiling = dom["floor"], dom["ceiling"]
    assert not floor["hidden"] and not ceiling["hidden"], dom
    # vehicle 3 at 2.5 m over a 2 m floor: 25 % of margin, above the 10 % alert fraction
    assert float(floor["value"]) == 2.5 and float(floor["margin"]) == pytest.approx(0.25)
    assert floor["alarm"] == "0" and "vehicle 3" in floor["text"], floor
    # vehicle 2 under its fence, not vehicle 1 (higher, under the config's 39 m)
    assert float(ceiling["value"]) == 29.5
    assert float(ceiling["margin"]) == pytest.approx((32.0 - 29.5) / 32.0, abs=1e-4)
    assert ceiling["alarm"] == "1", ceiling
    assert "vehicle 2 of 32 m FENCE_ALT_MAX" in ceiling["text"], ceiling


def test_a_swarm_without_floor_or_ceiling_shows_no_airspace_rows():
    dom = _page(UNBOUNDED)
    assert dom["floor"]["hidden"] and dom["floor"]["value"] == "", dom
    # vehicle 2's own fence still is a ceiling for vehicle 2
    assert not dom["ceiling"]["hidden"] and "FENCE_ALT_MAX" in dom["ceiling"]["text"], dom
