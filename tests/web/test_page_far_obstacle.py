"""The live map fits the swarm, not an obstacle far from it, as a person sees it in Debian's
headless Chromium: with a scenario obstacle 350 m east of a 40 m triangle, a map fitted to
both drew the three vehicles as one overlapping cluster. The triangle must fill the map,
the far obstacle sit as a marker at the map's right edge labelled with its distance, and an
obstacle within Delta of the swarm be drawn in place with its delta_o ring.

The page is served in this process (``web.server.LiveServer`` on a loopback port) with one
``live_snapshot``; the rendered DOM is compared with the snapshot's geometry."""
from __future__ import annotations


import numpy as np
import pytest

from swarmctl.monitor import Limits, ObstacleSample, VehicleSample
from swarmctl.web.snapshot import live_snapshot

from .chromium import Browser
from .live_server import ServedSnapshot

pytestmark = [pytest.mark.integration]
LIM = Limits(5.0, 50.0, 5.0, 0.1, 15.0, frozenset({(1, 2), (2, 3), (1, 3)}))
TRIANGLE = [(0.0, 0.0, 30.0), (40.0, 0.0, 30.0), (20.0, 34.64, 30.0)]
FAR = ObstacleSample("far", (390.0, 11.5, 30.0), (0.0, 0.0, 0.0), 2.0)   # 348 m east of 2
NEAR = ObstacleSample("near", (20.0, -20.0, 30.0), (0.0, 0.0, 0.0), 1.0)


def _snapshot() -> dict:
    vs = [VehicleSample(k + 1, p, heard=frozenset({1, 2, 3}) - {k + 1})
          for k, p in enumerate(TRIANGLE)]
    return live_snapshot(t_s=10.0, vehicles=vs, limits=LIM, obstacles=[FAR, NEAR],
                         swarm="far-page")


DRAWN = """(() => {
  const svg = document.getElementById('map');
  const at = (g) => g.getAttribute('transform').match(/translate\\(([-\\d.]+),([-\\d.]+)\\)/)
      .slice(1).map(Number);
  const vs = [1, 2, 3].map(id => document.querySelector(`g[data-vehicle-id="${id}"]`));
  const obs = (id) => document.querySelector(`g[data-obstacle-id="${id}"]`);
  if (vs.some(g => !g || !g.getAttribute('transform')) || !obs('far') || !obs('near')
      || !obs('far').getAttribute('transform')) return null;
  const o = (id) => ({at: at(obs(id)), far: obs(id).getAttribute('data-far'),
                      label: obs(id).querySelector('text').textContent,
                      ring: Number(obs(id).children[1].getAttribute('r'))});
  return {w: svg.clientWidth, h: svg.clientHeight, vehicles: vs.map(at), far: o('far'),
          near: o('near')};
})()"""


def test_the_map_fits_the_swarm_and_puts_a_far_obstacle_at_its_edge(tmp_path):
    srv = ServedSnapshot(_snapshot)
    try:
        with Browser(srv.srv.url) as b:
            dom = b.wait_for(DRAWN, timeout_s=30)
            b.screenshot(tmp_path / "far.png")
    finally:
        srv.close()
    w, h = dom["w"], dom["h"]
    v = np.array(dom["vehicles"], float)
    sides = [np.linalg.norm(v[a] - v[b]) for a, b in ((0, 1), (0, 2), (1, 2))]
    # the 40 m triangle (and the near obstacle's ring) fill the map: each side spans a
    # good part of it, not the few pixels of a map fitted to 390 m
    assert min(sides) > 0.4 * min(w, h), (sides, w, h)      # 245 px of 467 (78 fitted to both)
    assert max(sides) / min(sides) == pytest.approx(1.0, abs=0.02)
    far, near = dom["far"], dom["near"]
    assert far["far"] == "1" and near["far"] == "0", dom
    x, y = far["at"]
    assert w - 20 <= x <= w and 0 <= y <= h, (far, w, h)       # at the right edge, inside
    assert far["ring"] == 0 and far["label"] == "far 348 m", far
    # the near one in place: 20 m south of the triangle's base midpoint, its ring drawn
    mid = (v[0] + v[1]) / 2
    scale = sides[0] / 40.0
    assert near["at"] == pytest.approx([mid[0], mid[1] + 20.0 * scale], abs=1.0), (near, mid)
    assert near["ring"] == pytest.approx((1.0 + 5.0) * scale, rel=0.02) and near["label"] == "near"
