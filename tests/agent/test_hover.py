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
