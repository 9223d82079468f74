"""The rejoin pull: toward a lost neighbour's last heard position, never closer than
(Delta + D_s)/2 to it, so two vehicles that cannot hear each other stay apart."""
import numpy as np
import pytest

from swarmctl.control.rejoin import rejoin_force, rejoin_stop_m

DELTA, D_S, M = 50.0, 5.4, 0.5


def test_pull_points_at_the_last_heard_position_and_brakes_inside_the_stop_distance():
    u = rejoin_force([0, 0, 0], [0, 0, 0], [[60.0, 0.0, 0.0]], [40.0], M, 3.0)
    assert u == pytest.approx([M * 3.0, 0.0, 0.0])              # v_ref = 3 m/s toward it
    u = rejoin_force([0, 0, 0], [1.0, 0, 0], [[30.0, 0.0, 0.0]], [40.0], M, 3.0)
    assert u == pytest.approx([-M * 1.0, 0.0, 0.0])             # within 40 m: brake to rest


@pytest.mark.parametrize("heard_apart_m", [20.0, 40.0, 49.9])
@pytest.mark.parametrize("desired_m", [5.5, 40.0])
def test_two_deaf_vehicles_flying_to_where_they_heard_each_other_stay_beyond_d_s(
        heard_apart_m, desired_m):
    """Both lost the other (last heard heard_apart_m apart, both at rest) and hear nothing:
    each flies toward the other's last heard position; they never come within D_s."""
    stop = rejoin_stop_m(desired_m, DELTA, D_S, 3.0)
    assert stop >= (DELTA + D_S) / 2 + 3.0
    p = np.array([[0.0, 0.0, 0.0], [heard_apart_m, 0.0, 0.0]])
    last = p[::-1].copy()                     # where each last heard the other
    v = np.zeros((2, 3))
    dt, closest = 0.02, np.inf
    for _ in range(3000):                     # 60 s
        for k in range(2):
            u = rejoin_force(p[k], v[k], last[k:k + 1], [stop], M, 3.0)
            v[k] += u / M * dt
        p += v * dt
        closest = min(closest, np.linalg.norm(p[0] - p[1]))
    assert closest > D_S
    assert np.linalg.norm(v) < 0.05                          # and they came to rest
