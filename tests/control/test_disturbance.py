"""The disturbance observer's pieces (swarmctl/control/disturbance.py), hand-worked.

Observer: raw = (v1 - v0)/dt - (u - D v0)/m, filtered with k = 1 - exp(-dt/tau) and clipped
to a share of the hover envelope (g tan(tilt_max) horizontally, min(T_max/m - g, g - T_min/m)
vertically). Actuator lag: u' = (u_cmd - u)/tau held over dt: end u_cmd + (u0 - u_cmd) e,
mean u_cmd + (u0 - u_cmd) (tau/dt)(1 - e), e = exp(-dt/tau).
"""
import math

import numpy as np
import pytest

from swarmctl.control.disturbance import (
    G_MPS2,
    actuator_lag_step,
    clip_disturbance,
    disturbance_cap_mps2,
    disturbance_step1,
    heard_centroid,
    local_centroids,
    observer_step,
)


def test_the_cap_is_a_share_of_the_hover_envelope():
    """m = 0.5, T in [0.5, 10] N, tilt 35 deg, share 0.5: horizontal 0.5 g tan 35 = 3.4345;
    up 20 - 9.81 = 10.19, down 9.81 - 1 = 8.81: vertical 0.5 * 8.81 = 4.405."""
    assert G_MPS2 == 9.81
    cap = disturbance_cap_mps2(0.5, 0.5, 10.0, math.radians(35), 0.5)
    assert cap == pytest.approx([0.5 * 9.81 * math.tan(math.radians(35)), 4.405])
    up_bound = disturbance_cap_mps2(np.array([1.0]), 0.0, 12.0, 0.5, 1.0)
    assert up_bound[0, 1] == pytest.approx(12.0 - 9.81)      # up 2.19 < down 9.81
    weak = disturbance_cap_mps2(np.array([1.0, 1.0]), 0.0, np.array([9.0, 20.0]), 0.5, 1.0)
    assert weak[:, 1] == pytest.approx([0.0, 9.81])           # T_max below the weight: no margin
    assert weak.shape == (2, 2)


def test_clip_scales_the_horizontal_part_and_clips_the_vertical():
    """(30, 40, -50) into caps (10, 5): (6, 8, -5); (3, 4, 4) within: unchanged; +z clipped."""
    d = clip_disturbance([[30.0, 40.0, -50.0], [3.0, 4.0, 4.0], [0.0, 0.0, 9.0]],
                         [[10.0, 5.0], [5.0, 5.0], [1.0, 5.0]])
    assert d == pytest.approx(np.array([[6.0, 8.0, -5.0], [3.0, 4.0, 4.0], [0.0, 0.0, 5.0]]))
    src = np.array([[30.0, 40.0, 0.0]])
    clip_disturbance(src, [[10.0, 5.0]])
    assert src[0, 0] == 30.0                                    # the input is not modified


def test_observer_step_filters_the_raw_residual():
    """v0 = (1, 0, 0) -> v1 = (1.1, 0, 0) in 0.1 s under u = (0.5, 0, 0), m = 1, D = 0.01:
    raw = 1 - (0.5 - 0.01) = 0.51; k = 1 - exp(-0.1) with tau 1 s; from NaN: k raw, from 0.2:
    0.2 + k (0.51 - 0.2)."""
    k = 1 - math.exp(-0.1)
    args = ([[1.0, 0, 0]], [[1.1, 0, 0]], [[0.5, 0, 0]], 1.0, [[0.01, 0.01, 0.01]], 0.1, 1.0,
            [[100.0, 100.0]])
    assert observer_step([[np.nan] * 3], *args)[0] == pytest.approx([k * 0.51, 0, 0])
    assert observer_step([[0.2, 0, 0]], *args)[0] == pytest.approx([0.2 + k * 0.31, 0, 0])
    m2 = observer_step([[0.0, 0, 0]], [[0, 0, 0]], [[0, 0, 0.1]], [[0, 0, 0.5]], 2.0,
                       [[0.01] * 3], 0.1, 1.0, [[100.0, 100.0]])
    assert m2[0] == pytest.approx([0, 0, k * (1.0 - 0.25)])
    capped = observer_step([[np.nan] * 3], *args[:-1], [[0.01, 0.01]])
    assert capped[0] == pytest.approx([0.01, 0, 0])


def test_actuator_lag_exact_for_a_held_command():
    """u0 = 0, u_cmd = 1, dt 0.02, tau 0.1: e = exp(-0.2); end 1 - e = 0.18127,
    mean 1 - 5 (1 - e) = 0.09365. tau 0: no lag (copies); NaN u0 starts at u_cmd."""
    e = math.exp(-0.2)
    mean, end = actuator_lag_step(np.zeros((1, 3)), np.ones((1, 3)), 0.02, 0.1)
    assert end == pytest.approx(np.full((1, 3), 1 - e))
    assert mean == pytest.approx(np.full((1, 3), 1 - 5 * (1 - e)))
    cmd = np.array([[2.0, 0.0, -1.0]])
    m0, e0 = actuator_lag_step(np.zeros((1, 3)), cmd, 0.02, 0.0)
    assert np.array_equal(m0, cmd) and np.array_equal(e0, cmd) and m0 is not cmd
    assert e0 is not cmd and m0 is not e0
    m1, e1 = actuator_lag_step(np.full((1, 3), np.nan), cmd, 0.02, 0.1)
    assert m1 == pytest.approx(cmd) and e1 == pytest.approx(cmd)


def test_the_one_vehicle_step_by_hand():
    """disturbance_step1 with act_tau 0.1, dt 0.02, tau 1: u_model 0 -> 1 - e, mean force
    0.09365, v 0 -> 0.02 in dt (1 m/s^2), m = 1, D = 0: raw 1 - 0.09365, d from NaN: k raw;
    act_tau 0: the command itself."""
    e, k = math.exp(-0.2), 1 - math.exp(-0.02)
    d, um = np.full(3, np.nan), np.zeros(3)
    disturbance_step1(d, um, np.zeros(3), np.array([0.02, 0, 0]), np.array([1.0, 0, 0]), 1.0,
                      np.zeros(3), 0.02, 0.1, 1.0, 100.0, 100.0)
    assert um == pytest.approx([1 - e, 0, 0])
    assert d == pytest.approx([k * (1 - (1 - 5 * (1 - e))), 0, 0])
    d2, um2 = np.array([0.5, 0.0, 0.0]), np.full(3, np.nan)
    disturbance_step1(d2, um2, np.array([1.0, 0, 0]), np.array([1.0, 0, 0]),
                      np.array([1.0, 0, 0]), 2.0, np.full(3, 0.1), 0.02, 0.0, 1.0, 100.0, 100.0)
    assert um2 == pytest.approx([1.0, 0, 0])
    # raw = 0 - (1 - 0.1)/2 = -0.45: d = 0.5 + k (-0.95)
    assert d2 == pytest.approx([0.5 - 0.95 * k, 0, 0])


def test_the_one_vehicle_step_clips_into_the_caps():
    d, um = np.full(3, np.nan), np.zeros(3)
    disturbance_step1(d, um, np.zeros(3), np.array([3.0, 4.0, -9.0]), np.zeros(3), 1.0,
                      np.zeros(3), 1.0, 0.0, 1e-9, 1.0, 2.0)
    assert d == pytest.approx([0.6, 0.8, -2.0])
    d, um = np.full(3, np.nan), np.zeros(3)
    disturbance_step1(d, um, np.zeros(3), np.array([0.3, 0.4, 9.0]), np.zeros(3), 1.0,
                      np.zeros(3), 1.0, 0.0, 1e-9, 1.0, 2.0)
    assert d == pytest.approx([0.3, 0.4, 2.0])


def test_heard_centroid_only_from_the_whole_swarm():
    """3 rows of a 3-vehicle swarm: their mean on every row; of a 4-vehicle swarm: NaN."""
    p = np.array([[0.0, 0, 0], [3.0, 0, 0], [0.0, 6.0, 3.0]])
    assert heard_centroid(p, 3) == pytest.approx(np.tile([1.0, 2.0, 1.0], (3, 1)))
    assert np.isnan(heard_centroid(p, 4)).all() and heard_centroid(p, 4).shape == (3, 3)


def test_local_centroids_hear_strictly_within_the_range():
    """Vehicles at 0, 10, 20 m: with 20.5 m every one hears all; with 20 m (not < 20) the
    end ones miss each other, the middle one hears both."""
    p = np.array([[0.0, 0, 0], [10.0, 0, 0], [20.0, 0, 0]])
    assert local_centroids(p, 20.5) == pytest.approx(np.tile([10.0, 0, 0], (3, 1)))
    c = local_centroids(p, 20.0)
    assert np.isnan(c[0]).all() and np.isnan(c[2]).all() and c[1] == pytest.approx([10, 0, 0])


def test_whole_number_inputs_are_clipped_and_averaged_as_reals():
    """Integer-valued inputs (lists of ints) are numbers like any other: (30, 40, -50) into
    caps (10, 5) is (6, 8, -5) (the horizontal part scaled by 10/50), and the centroid of
    (0, 0, 0) and (1, 0, 0) is (0.5, 0, 0), not rounded to a whole metre."""
    assert clip_disturbance([[30, 40, -50]], [[10, 5]]) == pytest.approx(np.array([[6.0, 8.0, -5.0]]))
    assert heard_centroid([[0, 0, 0], [1, 0, 0]], 2) == pytest.approx(np.array([[0.5, 0, 0]] * 2))


def test_the_one_vehicle_step_scales_a_small_horizontal_estimate_into_a_small_cap():
    """Horizontal estimate (0.3, 0.4) (norm 0.5) into a 0.1 m/s^2 cap: scaled by 0.1/0.5 to
    (0.06, 0.08), its direction kept (raw = v1/dt with v0 = 0, u = 0, k = 1 - e^-1e9 = 1)."""
    d, um = np.full(3, np.nan), np.zeros(3)
    disturbance_step1(d, um, np.zeros(3), np.array([0.3, 0.4, 0.0]), np.zeros(3), 1.0,
                      np.zeros(3), 1.0, 0.0, 1e-9, 0.1, 2.0)
    assert d == pytest.approx([0.06, 0.08, 0.0])


def test_observer_step_divides_each_vehicle_by_its_own_mass():
    """Two vehicles, the same force u = (1, 2, 3) N from rest, no drag, no velocity change:
    raw = -u/m, so m = 1 gives -(1, 2, 3) and m = 2 gives -(0.5, 1, 1.5) m/s^2 (tau -> 0:
    k = 1, the estimate is the raw residual)."""
    u = np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]])
    d = observer_step(np.full((2, 3), np.nan), np.zeros((2, 3)), np.zeros((2, 3)), u,
                      np.array([1.0, 2.0]), np.zeros((2, 3)), 1.0, 1e-9, np.full((2, 2), 100.0))
    assert d == pytest.approx(np.array([[-1.0, -2.0, -3.0], [-0.5, -1.0, -1.5]]))


@pytest.mark.parametrize("tau_s", [0.0, 0.05])
def test_the_lag_step_gives_float_forces_for_an_integer_command(tau_s):
    """Forces are float64 whatever the command's dtype, with and without a lag: the
    observer's compiled kernels take float64 arrays (an integer array is another
    compiled specialisation of each)."""
    mean, end = actuator_lag_step(np.full((2, 3), np.nan), np.array([[1, 2, 3], [4, 5, 6]]),
                                  0.02, tau_s)
    assert mean.dtype == np.float64 and end.dtype == np.float64
    if tau_s == 0.0:
        np.testing.assert_array_equal(mean, [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
