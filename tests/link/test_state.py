"""GLOBAL_POSITION_INT / ATTITUDE_QUATERNION -> the swarm frame."""
import os

os.environ.setdefault("MAVLINK20", "1")

import numpy as np  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from swarmctl import frames  # noqa: E402
from swarmctl.link.state import VehicleState, attitude_from_quat_msg, position_from_gpi  # noqa: E402

ORIGIN = (-35.363261, 149.165230, 584.0)


def gpi(p_enu, rel_alt_m=0.0, v_ned_cms=(0, 0, 0)):
    lat, lon, alt = frames.enu_to_lla(np.asarray(p_enu, float), ORIGIN)
    return mav.MAVLink_global_position_int_message(
        1000, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
        int(rel_alt_m * 1000), *v_ned_cms, 0)


def test_gps_projects_into_swarm_frame_with_separate_homes():
    # two autopilots with different homes (each its own EKF origin): the swarm
    # frame comes from GPS only, so their separation is the true one.
    a, b = np.array([100.0, 50.0, 10.0]), np.array([-40.0, 60.0, 12.0])
    pa, va, lla, rel = position_from_gpi(gpi(a, 10.0, (300, -100, 50)), ORIGIN)
    pb, *_ = position_from_gpi(gpi(b, 2.0), ORIGIN)
    assert np.allclose(pa, a, atol=0.02) and np.allclose(pb, b, atol=0.02)   # 1e-7 deg ~ 1 cm
    assert abs(np.linalg.norm(pa - pb) - np.linalg.norm(a - b)) < 0.03
    assert np.allclose(va, [-1.0, 3.0, -0.5])      # NED cm/s -> ENU m/s
    assert rel == 10.0 and abs(lla[2] - (ORIGIN[2] + 10.0)) < 0.01
    s = VehicleState(1, "px4", lla=lla, rel_alt_m=rel)
    assert abs(s.home_amsl_m - ORIGIN[2]) < 0.01


def test_attitude_quaternion_to_r_enu_flu():
    q = frames.rot_to_quat(frames.euler_zyx_to_rot(np.radians([0.0, -10.0, 0.0])))
    m = mav.MAVLink_attitude_quaternion_message(5, *q, 0.1, 0.2, 0.3)
    r, w = attitude_from_quat_msg(m)
    # NED pitch -10, yaw 0 (north) = thrust axis tilted toward +North in ENU
    assert np.allclose(r[:, 2], [0.0, np.sin(np.radians(10)), np.cos(np.radians(10))], atol=1e-6)
    assert np.allclose(r[:, 0], [0.0, np.cos(np.radians(10)), -np.sin(np.radians(10))], atol=1e-6)
    assert np.allclose(w, [0.1, -0.2, -0.3])


def test_no_fix_and_broken_quaternion_are_rejected():
    m = mav.MAVLink_global_position_int_message(1, 0, 0, 5000, 0, 0, 0, 0, 0)
    assert position_from_gpi(m, ORIGIN) is None          # ArduPilot before EKF origin
    for q in ((0.0, 0.0, 0.0, 0.0), (float("nan"), 0, 0, 0), (2.0, 0, 0, 0)):
        assert attitude_from_quat_msg(mav.MAVLink_attitude_quaternion_message(1, *q, 0, 0, 0)) is None
