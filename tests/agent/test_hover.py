"""Hover-throttle estimator: a vertical point mass flown through a throttle
mapping with a wrong hover parameter, velocity quantised as GLOBAL_POSITION_INT
sends it (1 cm/s), 50 Hz, motor lag 20 ms."""
import math

import numpy as np
import pytest

from swarmctl.agent import hover as he

G = 9.81
M, D = 0.5, 0.01


def fly(h_true, h_param, angle_boost=False, tilt_rad=0.0, seconds=20.0, estimate=True):
    """Hold altitude with a PD on z; thrust mapped with the estimate (or the parameter)."""
    dt, lag = 0.02, 0.02
    z = vz = 0.0
    thrust_n = M * G
    est = he.initial(h_param)
    b3z = math.cos(tilt_rad)
    t, log = 0.0, []
    for _ in range(int(seconds / dt)):
        vz_meas = round(vz * 100) / 100
        if estimate:
            est = he.update(est, t, vz_meas, D / M, dt)
        h = est.hover if estimate else h_param
        f_z = M * (G - 2.0 * vz_meas - 1.0 * z)                 # wanted vertical force
        thr = h * f_z / (M * G) * (1.0 if angle_boost else 1.0 / b3z)
        thr = min(max(thr, 0.0), 1.0)
        est = he.sent(est, thr, b3z, angle_boost)
        applied_thr = thr / b3z if angle_boost else thr          # ArduCopter's boost
        for _ in range(10):                                      # 2 ms physics
            target = applied_thr / h_true * M * G
            thrust_n += (target - thrust_n) * (0.002 / lag)
            a = thrust_n * b3z / M - G - D / M * vz
            vz += a * 0.002
            z += vz * 0.002
        t += dt
        log.append((t, z, vz, h))
    return est, np.array(log)


@pytest.mark.parametrize("boost, tilt", [(False, 0.0), (False, 0.3), (True, 0.3)])
def test_hover_estimate_converges_from_a_7_percent_wrong_parameter(boost, tilt):
    """MOT_THST_HOVER 7 % above the true hover throttle (as on ArduCopter SITL): the
    estimate reaches the true value within 1 % in 10 s and the altitude error of the
    hold (no integral action) goes from ~0.7 m to centimetres."""
    h_true = 0.364
    est, log = fly(h_true, 0.39, angle_boost=boost, tilt_rad=tilt)
    assert est.hover == pytest.approx(h_true, rel=0.01)
    assert np.all(np.abs(log[log[:, 0] > 10.0, 3] / h_true - 1) < 0.01)
    assert abs(log[-1, 1]) < 0.05
    _, without = fly(h_true, 0.39, angle_boost=boost, tilt_rad=tilt, estimate=False)
    assert without[-1, 1] > 0.5     # the bias the estimator removes


def test_hover_estimate_stays_put_when_the_parameter_is_right():
    est, log = fly(0.5, 0.5, seconds=30.0)
    assert np.all(np.abs(log[:, 3] / 0.5 - 1) < 0.005)


def test_saturated_or_missing_samples_are_not_used():
    est = he.initial(0.5)
    est = he.update(est, 0.0, 0.0, 0.0, 0.02)
    est = he.sent(est, 1.0, 1.0, False)                # at the limit: says nothing
    est = he.update(est, 0.02, 5.0, 0.0, 0.02)
    assert est.updates == 0 and est.hover == 0.5
    est = he.sent(est, 0.5, 1.0, False)
    est = he.update(est, 1.0, 0.0, 0.0, 0.02)           # a 1 s gap: restart, no update
    assert est.updates == 0
    est = he.sent(est, 0.5, 1.0, False)
    est = he.update(est, 1.02, float("nan"), 0.0, 0.02)
    assert est.updates == 0 and est.hover == 0.5
    est = he.sent(est, 0.5, 1.0, False)
    est = he.update(est, 1.04, 0.0, 0.0, 0.02)          # after a NaN: restart, still finite
    assert est.updates == 0 and est.hover == 0.5
    est = he.sent(est, 0.5, 1.0, False)
    est = he.update(est, 1.06, 0.0, 0.0, 0.02)          # a good pair again: used
    assert est.updates == 1 and math.isfinite(est.hover)


def _climbing_samples(ht, mode, n=100, dt=0.02, a_mps2=2.0):
    """n samples of a vehicle accelerating up at a_mps2 while we send the hover
    throttle of the parameter (0.5): under our setpoints that says h < 0.5."""
    for k in range(n):
        ht.for_sample(k * dt, a_mps2 * k * dt, mode)
        ht.sent(0.5, 1.0)
    return ht


def test_hover_estimator_learns_only_in_the_attitude_setpoint_mode():
    """In the autopilot's own modes (its failsafe hold, AUTO.LOITER) the vertical motion
    is the autopilot's, not our throttle's: those samples must not move the estimate,
    and the first sample back in the attitude mode must not pair with a throttle sent
    before the switch. The same samples in OFFBOARD do move it (a 2 m/s^2 climb on
    throttle 0.5 means h = 0.5 g/(g + 2) ~ 0.415)."""
    ours = _climbing_samples(he.HoverThrottle(0.5, False, 0.0, 0.02, {"OFFBOARD"}), "OFFBOARD")
    assert ours.est.updates > 50 and ours.hover < 0.47           # learned from our throttle
    theirs = _climbing_samples(he.HoverThrottle(0.5, False, 0.0, 0.02, {"OFFBOARD"}),
                               "AUTO.LOITER")
    assert theirs.est.updates == 0 and theirs.hover == 0.5        # nothing learned
    # back in OFFBOARD: the throttle sent under AUTO.LOITER was not recorded, so the
    # first sample restarts the pair and only the one after it is used
    theirs.for_sample(2.0, 4.0, "OFFBOARD")
    assert theirs.est.updates == 0
    theirs.sent(0.5, 1.0)
    theirs.for_sample(2.02, 4.0, "OFFBOARD")
    assert theirs.est.updates == 1


# --- one step of the filter, by hand ------------------------------------------------
def test_the_prior_is_the_parameter_15_percent_uncertain():
    """theta = 1/h = 2 for h = 0.5; sigma = 0.15 theta = 0.3, var = 0.09."""
    est = he.initial(0.5)
    assert (est.hover, est.hover_param, est.theta) == (0.5, 0.5, 2.0)
    assert est.var == pytest.approx(0.09, rel=1e-12)
    assert he.initial(0.5, prior_std=0.1).var == pytest.approx(0.04, rel=1e-12)
    assert est.updates == 0 and est.t_s is None and est.thrust_x is None


def _step_by_hand(theta, var, y_f, x_f, y, x, dt, p=he.HoverEstimatorParams()):
    """The module docstring's filter written out: low-pass, then a scalar Kalman step."""
    alpha = dt / (p.tau_s + dt)
    y_f = y if y_f is None else y_f + alpha * (y - y_f)
    x_f = x if x_f is None else x_f + alpha * (x - x_f)
    var = var + p.process_std_per_s ** 2 * dt
    k = var * x_f / (x_f * x_f * var + p.meas_std_mps2 ** 2)
    return theta + k * (y_f - x_f * theta), (1.0 - k * x_f) * var, y_f, x_f


def test_two_updates_follow_the_low_pass_and_the_kalman_step():
    """a_z + g + (d/m) v_z = theta x: climbing 1 m/s, +1 m/s^2 on throttle 0.5 level
    (x = g 0.5), drag 0.1/s: y = 1 + 9.81 + 0.1 = 10.91; then level at 1.02 m/s on
    throttle 0.6: y = 9.81 + 0.102."""
    est = he.update(he.initial(0.5), 0.0, 1.0, 0.1, 0.02)       # the first sample: no pair
    assert (est.t_s, est.v_z_mps, est.updates, est.y_f) == (0.0, 1.0, 0, None)
    est = he.sent(est, 0.5, 1.0, False)
    assert est.thrust_x == pytest.approx(9.81 * 0.5)
    est = he.update(est, 0.02, 1.02, 0.1, 0.02)
    theta, var, y_f, x_f = _step_by_hand(2.0, 0.09, None, None, 10.91, 4.905, 0.02)
    assert est.updates == 1 and est.thrust_x is None and (est.t_s, est.v_z_mps) == (0.02, 1.02)
    assert est.y_f == pytest.approx(10.91) and est.x_f == pytest.approx(4.905)
    assert est.theta == pytest.approx(theta, rel=1e-9) and est.var == pytest.approx(var, rel=1e-9)
    assert est.hover == pytest.approx(1.0 / theta, rel=1e-9)
    est = he.sent(est, 0.6, 1.0, False)
    est = he.update(est, 0.04, 1.02, 0.1, 0.02)
    theta, var, y_f, x_f = _step_by_hand(theta, var, y_f, x_f, 9.81 + 0.102, 9.81 * 0.6, 0.02)
    assert est.updates == 2
    assert est.y_f == pytest.approx(y_f, rel=1e-9) and est.x_f == pytest.approx(x_f, rel=1e-9)
    assert est.theta == pytest.approx(theta, rel=1e-9) and est.var == pytest.approx(var, rel=1e-9)


def test_a_sample_at_the_same_time_or_after_a_gap_restarts_the_low_pass():
    """dt must be > 0 and at most 3 periods (3 x 0.5 s = 1.5 s here)."""
    def pending(t_s, y_f=1.0):
        return he.HoverEstimate(0.5, 0.5, 2.0, 0.09, t_s=t_s, v_z_mps=0.0, thrust_x=4.905,
                                y_f=y_f, x_f=y_f)
    for dt in (0.0, 1.5001):
        est = he.update(pending(10.0), 10.0 + dt, 0.0, 0.0, 0.5)
        assert est.updates == 0 and est.y_f is None and est.x_f is None
        assert est.thrust_x is None and est.t_s == 10.0 + dt
    est = he.update(pending(10.0), 11.5, 0.0, 0.0, 0.5)             # exactly 3 periods: used
    assert est.updates == 1


@pytest.mark.parametrize("theta, hover", [
    (0.8, 1.25),          # 1/theta within [0.6, 1.5] x 0.9: as it is
    (10.0, 0.54),         # 0.1 below 0.6 x 0.9
    (0.5, 1.35),          # 2.0 above 1.5 x 0.9
    (0.0, 1.35),          # no thrust needed to hover is no estimate: the upper bound
    (-1.0, 1.35),
])
def test_the_estimate_is_kept_within_the_bounds_of_the_parameter(theta, hover):
    """With no process noise and var 0 the gain is 0: theta stays, only the clamp acts."""
    p = he.HoverEstimatorParams(process_std_per_s=0.0)
    est = he.HoverEstimate(0.9, 0.9, theta, 0.0, t_s=0.0, v_z_mps=0.0, thrust_x=4.905)
    est = he.update(est, 0.02, 0.0, 0.0, 0.02, p)
    assert est.hover == pytest.approx(hover, rel=1e-12)
    assert est.theta == pytest.approx(1.0 / hover, rel=1e-12)


@pytest.mark.parametrize("throttle, b3z, usable", [
    (0.02, 1.0, False), (0.0201, 1.0, True), (0.98, 1.0, False), (0.9799, 1.0, True),
    (0.5, math.cos(math.radians(45.0)), False), (0.5, math.cos(math.radians(44.9)), True)])
def test_a_throttle_at_its_limits_or_a_45_degree_tilt_is_not_used(throttle, b3z, usable):
    est = he.sent(he.initial(0.5), throttle, b3z, False)
    assert (est.thrust_x is not None) is usable
    if usable:
        assert est.thrust_x == pytest.approx(9.81 * throttle * b3z)


def test_hover_throttle_without_the_estimate_is_the_parameter():
    ht = he.HoverThrottle(0.45, False, 0.0, 0.02, {"OFFBOARD"}, enabled=False)
    assert ht.est is None and ht.hover == 0.45 and type(ht.hover) is float
    assert ht.for_sample(0.0, 0.0, "OFFBOARD") == 0.45
    ht.sent(0.5, 1.0)
    assert ht.est is None


def test_hover_throttle_records_the_throttle_with_its_thrust_axis():
    """Angle boost (ArduCopter): x = g t; without: x = g t b3_z."""
    for boost, x in ((True, 9.81 * 0.5), (False, 9.81 * 0.5 * 0.8)):
        ht = he.HoverThrottle(0.5, boost, 0.0, 0.02, {"OFFBOARD"})
        ht.sent(0.5, 0.8)                          # before any sample: not ours yet
        assert ht.est.thrust_x is None
        ht.for_sample(0.0, 0.0, "OFFBOARD")
        ht.sent(0.5, 0.8)
        assert ht.est.thrust_x == pytest.approx(x)


def test_hover_throttle_uses_its_own_estimator_parameters():
    """max_tilt 10 deg: a 20 deg tilt is not used; a gap factor of 1: a 1.5-period gap
    restarts (the defaults would use both)."""
    p = he.HoverEstimatorParams(max_tilt_rad=math.radians(10.0), max_gap_factor=1.0)
    ht = he.HoverThrottle(0.5, False, 0.0, 0.02, {"OFFBOARD"}, p=p)
    ht.for_sample(0.0, 0.0, "OFFBOARD")
    ht.sent(0.5, math.cos(math.radians(20.0)))
    assert ht.est.thrust_x is None
    ht.sent(0.5, 1.0)
    ht.for_sample(0.03, 0.0, "OFFBOARD")
    assert ht.est.updates == 0


def test_a_sample_in_the_autopilots_mode_forgets_the_pending_pair():
    ht = he.HoverThrottle(0.5, False, 0.0, 0.02, {"OFFBOARD"})
    ht.for_sample(0.0, 0.0, "OFFBOARD")
    ht.sent(0.5, 1.0)
    ht.for_sample(0.02, 0.0, "OFFBOARD")
    ht.sent(0.5, 1.0)
    assert ht.est.y_f is not None and ht.est.thrust_x is not None
    ht.for_sample(0.04, 0.0, "AUTO.LOITER")
    assert ht.est.thrust_x is None and ht.est.y_f is None and ht.est.x_f is None
