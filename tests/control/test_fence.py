"""The geofence row of the safety layer (mission.fence, docs/paper-mapping.md item 35): the
connectivity barrier to the cylinder's axis on horizontal distance,
h = sqrt(2 alpha (R - margin - rho)) - rho', dh/dt >= -gamma h."""
import numpy as np
import pytest

from swarmctl.control import safety

M, G = 0.5, 9.81
LIMITS = (0.05 * M * G, 2.0 * M * G, np.radians(35.0))
DRAG = np.full(3, 0.01)
BASE = dict(comm_limit_m=49.6, separation_m=5.4, obstacle_clearance_m=5.4, gamma_ps=1.0,
            lookahead_s=0.0, floor_margin_m=1.0)
CENTRE, RADIUS = (10.0, -5.0), 20.0


def _fly(v0, push_n, fence: bool, t_s=12.0, dt=0.01):
    """A point mass from the fence's centre at v0, pushed by a constant force (m a = u - D v
    under the filter): its largest horizontal distance from the centre and its last one."""
    params = safety.SafetyParams(**BASE, **(dict(fence_centre_m=CENTRE, fence_radius_m=RADIUS)
                                            if fence else {}))
    p = np.array([CENTRE[0], CENTRE[1], 30.0])
    v = np.array(v0, float)
    far = 0.0
    for _ in range(int(t_s / dt)):
        u = safety.safety_filter(p[None], v[None], np.array(push_n, float)[None],
                                 np.zeros(0, int), np.zeros(0, int), np.zeros(0, bool),
                                 np.zeros((0, 3)), np.zeros((0, 3)), np.full(1, np.nan), M,
                                 DRAG[None], *LIMITS, params).u_n[0]
        v = v + dt * (u - DRAG * v) / M
        p = p + dt * v
        far = max(far, float(np.hypot(p[0] - CENTRE[0], p[1] - CENTRE[1])))
    return far, float(np.hypot(p[0] - CENTRE[0], p[1] - CENTRE[1]))


@pytest.mark.parametrize("v0, push", [((6.0, 0.0, 0.0), (0.0, 0.0, 0.0)),          # coasting
                                      ((3.0, 4.0, 0.0), (0.6, 0.8, 0.0)),          # and pushed
                                      ((0.0, -2.0, 0.5), (0.0, -1.5, 0.0))])
def test_a_vehicle_flying_out_stops_inside_the_fence_barrier(v0, push):
    """R = 20 m, its barrier 1 m inside: without the row the vehicle leaves the fence."""
    free, _ = _fly(v0, push, fence=False)
    assert free > RADIUS
    far, last = _fly(v0, push, fence=True)
    assert far < RADIUS - 1.0 + 0.05 and last < RADIUS - 1.0 + 0.05, (far, last)


def test_inside_and_still_the_row_changes_nothing():
    params = safety.SafetyParams(**BASE, fence_centre_m=CENTRE, fence_radius_m=RADIUS)
    u = np.array([[0.3, -0.2, 0.1]])
    out = safety.safety_filter(np.array([[CENTRE[0] + 5.0, CENTRE[1], 30.0]]), np.zeros((1, 3)), u,
                               np.zeros(0, int), np.zeros(0, int), np.zeros(0, bool),
                               np.zeros((0, 3)), np.zeros((0, 3)), np.full(1, np.nan), M,
                               DRAG[None], *LIMITS, params)
    assert out.u_n == pytest.approx(u) and not out.active[0]
