"""Flavour registry: modes, param encoding, setpoint semantics, thrust rule."""
import math

import numpy as np
import pytest

from swarmctl.link import flavours as fl
from swarmctl.link.flavours import VehicleConfigError


def test_registry_from_heartbeat_autopilot():
    assert fl.flavour_for_autopilot(12) is fl.PX4
    assert fl.flavour_for_autopilot(3) is fl.ARDUPILOT
    with pytest.raises(fl.UnknownFlavourError, match="autopilot=8"):
        fl.flavour_for_autopilot(8)
    assert fl.get_flavour("PX4") is fl.PX4


def test_px4_modes_encode_decode():
    assert fl.PX4.encode_mode("OFFBOARD") == (6 << 16, 6.0, 0.0)
    assert fl.PX4.encode_mode("posctl")[0] == 3 << 16
    assert fl.PX4.encode_mode("AUTO.LOITER")[0] == (4 << 16) | (3 << 24)
    assert fl.PX4.encode_mode("AUTO.LAND")[0] == (4 << 16) | (6 << 24)
    assert fl.PX4.encode_mode("AUTO.TAKEOFF")[1:] == (4.0, 2.0)
    for name in fl.PX4.modes:
        assert fl.PX4.decode_mode(fl.PX4.encode_mode(name)[0]) == name
    assert fl.PX4.decode_mode((3 << 16) | (1 << 24)) == "POSCTL"   # POSCTL sub-mode (orbit)
    assert fl.PX4.decode_mode(99 << 16).startswith("UNKNOWN")
    assert fl.PX4.type_mask == 7 and fl.PX4.attitude_mode == "OFFBOARD" and fl.PX4.prestream_s > 1.0


def test_ardupilot_modes_encode_decode():
    want = {"GUIDED": 4, "GUIDED_NOGPS": 20, "LOITER": 5, "LAND": 9, "BRAKE": 17, "STABILIZE": 0}
    for name, num in want.items():
        assert fl.ARDUPILOT.encode_mode(name) == (num, float(num), 0.0)
        assert fl.ARDUPILOT.decode_mode(num) == name
    assert fl.ARDUPILOT.attitude_modes == {"GUIDED", "GUIDED_NOGPS"}
    with pytest.raises(ValueError, match="unknown mode"):
        fl.ARDUPILOT.encode_mode("OFFBOARD")


def test_param_value_decoding_bytewise_and_c_cast():
    assert fl.decode_param_value(1.4e-45, 6, bytewise=True) == 1
    assert fl.PX4.decode_param(1.4e-45, 6) == 1
    for v, t in ((1, 6), (-1, 6), (123456, 6), (200, 1), (-5, 2), (4000, 3), (-300, 4)):
        assert fl.decode_param_value(fl.encode_param_value(v, t, True), t, True) == v
    assert fl.encode_param_value(1, 6, True) == pytest.approx(1.4e-45, rel=0.01)
    assert fl.ARDUPILOT.decode_param(8.0, 6) == 8 and isinstance(fl.ARDUPILOT.decode_param(8.0, 6), int)
    assert fl.ARDUPILOT.encode_param(8, 6) == 8.0
    assert fl.PX4.decode_param(0.5, 9) == 0.5 and fl.PX4.encode_param(0.5, 9) == 0.5


AP_OK = {"GUID_OPTIONS": 8, "ATC_ANGLE_BOOST": 0, "MOT_THST_HOVER": 0.39, "GUID_TIMEOUT": 3.0}


def test_ardupilot_guid_options_refused_with_clear_message():
    p = dict(AP_OK, GUID_OPTIONS=0)
    with pytest.raises(VehicleConfigError, match=r"GUID_OPTIONS=0.*bit 3.*GUID_OPTIONS=8"):
        fl.ARDUPILOT.check_semantics(p, allow_set=False)
    with pytest.raises(VehicleConfigError, match="GUID_OPTIONS"):
        fl.ARDUPILOT.check_semantics(dict(AP_OK, GUID_OPTIONS=7), allow_set=False)
    sem = fl.ARDUPILOT.check_semantics(p, allow_set=True)
    assert sem.to_set == {"GUID_OPTIONS": 8.0}
    assert fl.ARDUPILOT.check_semantics(dict(AP_OK, GUID_OPTIONS=9), False).to_set == {}
    missing = {k: v for k, v in AP_OK.items() if k != "GUID_OPTIONS"}
    with pytest.raises(VehicleConfigError, match="GUID_OPTIONS could not be read"):
        fl.ARDUPILOT.check_semantics(missing, allow_set=True)


def test_ardupilot_angle_boost_and_hover():
    sem = fl.ARDUPILOT.check_semantics(dict(AP_OK, ATC_ANGLE_BOOST=1), allow_set=False)
    assert sem.angle_boost and sem.to_set == {} and sem.hover_thrust == 0.39
    sem = fl.ARDUPILOT.check_semantics(dict(AP_OK, ATC_ANGLE_BOOST=1), allow_set=True)
    assert not sem.angle_boost and sem.to_set == {"ATC_ANGLE_BOOST": 0.0}
    assert sem.setpoint_timeout_s == 3.0
    with pytest.raises(VehicleConfigError, match="MOT_THST_HOVER"):
        fl.ARDUPILOT.check_semantics({**AP_OK, "MOT_THST_HOVER": 0.0}, False)


def test_px4_semantics():
    sem = fl.PX4.check_semantics({"MPC_THR_HOVER": 0.5, "COM_OF_LOSS_T": 1.0,
                                  "COM_OBL_RC_ACT": 0}, allow_set=False)
    assert sem.hover_thrust == 0.5 and not sem.angle_boost and sem.setpoint_timeout_s == 1.0
    with pytest.raises(VehicleConfigError, match="MPC_THR_HOVER"):
        fl.PX4.check_semantics({}, allow_set=True)


def test_thrust_rule_and_angle_boost_precompensation():
    m, g, h = 1.5, fl.G_MPS2, 0.39
    plain = fl.SetpointSemantics(hover_thrust=h)
    up = np.array([0.0, 0.0, 1.0])
    assert fl.thrust_norm_from_force([0, 0, m * g], up, m, plain) == pytest.approx(h)
    c = math.cos(math.radians(10))
    bz = np.array([0.0, math.sin(math.radians(10)), c])
    f_hold = bz * m * g / c                        # tilted, holding altitude
    assert fl.thrust_norm_from_force(f_hold, bz, m, plain) == pytest.approx(h / c)
    # the autopilot boosts by 1/cos(current lean): send the pre-multiplied value
    boost = fl.SetpointSemantics(hover_thrust=h, angle_boost=True)
    assert fl.thrust_norm_from_force(f_hold, bz, m, boost) == pytest.approx(h)
    # projection on the current axis: vertical force seen by a tilted vehicle
    assert fl.thrust_norm_from_force([0, 0, m * g], bz, m, plain) == pytest.approx(h * c)
    assert fl.thrust_norm_from_force([0, 0, 10 * m * g], up, m, plain) == 1.0
    assert fl.thrust_norm_from_force([0, 0, -m * g], up, m, plain) == 0.0
    assert fl.tilt_rad(bz) == pytest.approx(math.radians(10))


def test_takeoff_param7_reference():
    assert fl.ARDUPILOT.takeoff_param7(10.0, 488.0) == 10.0       # above home
    assert fl.PX4.takeoff_param7(10.0, 488.0) == 498.0             # AMSL
    assert math.isnan(fl.PX4.takeoff_param7(10.0, None))
