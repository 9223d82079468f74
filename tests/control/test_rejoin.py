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


def test_the_stop_distance_is_d_ij_or_the_midpoint_bound_plus_the_braking_run():
    """stop = max(d_ij, (Delta + D_s)/2) + v_rejoin / k: 40 + 3 for d_ij = 40 m, and
    (50 + 5.4)/2 + 3 = 30.7 m for a close slot; a gain of 2/s halves the braking run."""
    assert rejoin_stop_m(40.0, DELTA, D_S, 3.0) == pytest.approx(43.0)
    assert rejoin_stop_m(5.5, DELTA, D_S, 3.0) == pytest.approx(30.7)
    assert rejoin_stop_m(5.5, DELTA, D_S, 3.0, gain_ps=2.0) == pytest.approx(29.2)


def test_no_lost_neighbour_gives_no_force():
    assert rejoin_force([1.0, 2.0, 3.0], [1.0, 0.0, 0.0], np.zeros((0, 3)), [], M, 3.0) == \
        pytest.approx([0.0, 0.0, 0.0])


def test_the_pull_heads_for_the_mean_direction_of_the_far_lost_neighbours_only():
    """Two lost neighbours far east and far north (each farther than its stop): v_ref is
    3 m/s along unit(e + n) = (1, 1, 0)/sqrt 2; a third within its stop distance adds
    nothing; u = m k (v_ref - v) with the vehicle's own velocity and the gain given."""
    lost = [[100.0, 0.0, 0.0], [0.0, 60.0, 0.0], [0.0, -10.0, 0.0]]
    stop = [40.0, 40.0, 40.0]
    u = rejoin_force([0, 0, 0], [0.5, 0.0, -1.0], lost, stop, M, 3.0, gain_ps=2.0)
    v_ref = 3.0 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    assert u == pytest.approx(M * 2.0 * (v_ref - np.array([0.5, 0.0, -1.0])))


@pytest.mark.parametrize("gap_m, pulled", [(40.0, False), (40.01, True)])
def test_the_pull_stops_at_the_stop_distance(gap_m, pulled):
    """Pulled only while strictly farther than stop_m: at 40 m it brakes (v_ref = 0)."""
    u = rejoin_force([0, 0, 0], [0, 0, 0], [[0.0, gap_m, 0.0]], [40.0], M, 3.0)
    assert u == pytest.approx([0.0, M * 3.0 if pulled else 0.0, 0.0])


def test_two_far_lost_neighbours_on_opposite_sides_cancel_and_the_vehicle_brakes():
    """Their unit directions sum to zero: no heading, v_ref = 0, u = -m k v."""
    u = rejoin_force([0, 0, 0], [1.0, 2.0, 0.0], [[60.0, 0.0, 0.0], [-60.0, 0.0, 0.0]],
                     [40.0, 40.0], M, 3.0)
    assert u == pytest.approx([-M * 1.0, -M * 2.0, 0.0])
