"""The flavours' readings of autopilot parameters and thrust, pinned exactly
(swarmctl/link/flavours.py): each check_semantics outcome compared whole (hover,
boost, setpoint timeout, params to set, the notes an operator reads), the
refusals naming the flavour, the parameter and the fix, the plausibility
bounds at their edges, and the force -> thrust mapping with a non-unit thrust
axis, an explicit hover estimate and the angle-boost floor."""
import math
import struct

import numpy as np
import pytest

from swarmctl.link import flavours as fl
from swarmctl.link.flavours import (ARDUPILOT, PX4, SetpointSemantics, UnknownFlavourError,
                                    VehicleConfigError)

AP_OK = {"GUID_OPTIONS": 8, "ATC_ANGLE_BOOST": 0, "MOT_THST_HOVER": 0.35, "GUID_TIMEOUT": 3.0}
PX4_OK = {"MPC_THR_HOVER": 0.5, "COM_OF_LOSS_T": 1.0, "COM_OBL_RC_ACT": 0}


def test_arducopter_semantics_whole():
    assert ARDUPILOT.check_semantics(AP_OK, allow_set=False) == SetpointSemantics(
        0.35, False, 3.0, {}, ())
    # bit 3 clear, allowed to set: GUID_OPTIONS 2 -> 10, boost 1 -> 0, timeout unreadable
    sem = ARDUPILOT.check_semantics({**AP_OK, "GUID_OPTIONS": 2, "ATC_ANGLE_BOOST": 1,
                                     "GUID_TIMEOUT": None}, allow_set=True)
    assert sem == SetpointSemantics(0.35, False, None, {"GUID_OPTIONS": 10.0,
                                                        "ATC_ANGLE_BOOST": 0.0},
                                    ("GUID_OPTIONS 2 -> 10 (thrust is thrust)",
                                     "ATC_ANGLE_BOOST 1 -> 0",
                                     "GUID_TIMEOUT unreadable (default 3 s)"))
    # boost on, not allowed to change it: pre-compensated
    sem = ARDUPILOT.check_semantics({**AP_OK, "ATC_ANGLE_BOOST": 1}, allow_set=False)
    assert sem == SetpointSemantics(0.35, True, 3.0, {}, (
        "ATC_ANGLE_BOOST=1: thrust pre-multiplied by cos(current tilt)",))
    # boost unreadable: assumed on (the ArduCopter default), never set blind
    for allow in (False, True):
        sem = ARDUPILOT.check_semantics({**AP_OK, "ATC_ANGLE_BOOST": None}, allow_set=allow)
        assert sem == SetpointSemantics(0.35, True, 3.0, {}, (
            "ATC_ANGLE_BOOST unreadable: assuming 1 (boost pre-compensated)",
            "ATC_ANGLE_BOOST=1: thrust pre-multiplied by cos(current tilt)"))


def test_arducopter_refusals_name_the_parameter_and_the_fix():
    with pytest.raises(VehicleConfigError) as e:
        ARDUPILOT.check_semantics({**AP_OK, "GUID_OPTIONS": 2}, allow_set=False)
    assert "GUID_OPTIONS=2 has bit 3 (value 8) clear" in str(e.value)
    assert "Fix: set GUID_OPTIONS=10 (param set GUID_OPTIONS 10)" in str(e.value)
    for name in ("GUID_OPTIONS", "MOT_THST_HOVER"):
        with pytest.raises(VehicleConfigError) as e:
            ARDUPILOT.check_semantics({**AP_OK, name: None}, allow_set=True)
        assert str(e.value).startswith(f"ardupilot: parameter {name} could not be read")


def test_px4_semantics_whole():
    # MC_ROLL_P / MC_PITCH_P unread: PX4's default 6.5 (1/6.5 s) behind the rate loop
    lag = 1.0 / 6.5 + 0.035
    assert PX4.check_semantics(PX4_OK, allow_set=False) == SetpointSemantics(
        0.5, False, 1.0, {}, ("offboard loss action COM_OBL_RC_ACT=0",), pytest.approx(lag))
    sem = PX4.check_semantics({"MPC_THR_HOVER": 0.4}, allow_set=True)
    assert sem == SetpointSemantics(0.4, False, None, {},
                                    ("COM_OF_LOSS_T unreadable (default 1.0 s)",),
                                    pytest.approx(lag))
    assert sem.angle_boost is False and sem.to_set == {}
    with pytest.raises(VehicleConfigError) as e:
        PX4.check_semantics({}, allow_set=True)
    assert str(e.value).startswith("px4: parameter MPC_THR_HOVER could not be read")


@pytest.mark.parametrize("flavour,params,name", [(PX4, PX4_OK, "MPC_THR_HOVER"),
                                                 (ARDUPILOT, AP_OK, "MOT_THST_HOVER")])
def test_hover_thrust_plausible_only_strictly_inside_5_to_95_percent(flavour, params, name):
    for bad in (0.05, 0.95, 0.0, 1.5):
        with pytest.raises(VehicleConfigError) as e:
            flavour.check_semantics({**params, name: bad}, allow_set=False)
        assert f"{flavour.name}: {name}={bad} is implausible (expected 0.05..0.95)" in str(e.value)
    for ok in (0.051, 0.949):
        assert flavour.check_semantics({**params, name: ok}, allow_set=False).hover_thrust == ok


def test_thrust_from_force_with_a_non_unit_axis_an_estimate_and_the_boost_floor():
    sem = SetpointSemantics(0.5)
    m, g = 2.0, fl.G_MPS2
    up = np.array([0.0, 0.0, m * g])
    # the axis' length does not matter, only its direction
    assert fl.thrust_norm_from_force(up, np.array([0.0, 0.0, 3.0]), m, sem) == pytest.approx(0.5)
    tilted = np.array([0.0, math.sin(0.5), math.cos(0.5)]) * 4.0
    assert fl.thrust_norm_from_force(up, tilted, m, sem) == pytest.approx(0.5 * math.cos(0.5))
    # an explicit hover estimate replaces the parameter's
    assert fl.thrust_norm_from_force(up, np.array([0, 0, 1.0]), m, sem, hover_thrust=0.4) == \
        pytest.approx(0.4)
    boost = SetpointSemantics(0.5, angle_boost=True)
    assert fl.thrust_norm_from_force(up, tilted, m, boost) == pytest.approx(0.5 * math.cos(0.5) ** 2)
    # beyond ~84 deg ArduCopter's boost is capped at 1/0.1: pre-multiplied by 0.1, not cos
    steep = np.array([0.0, math.sin(1.5), math.cos(1.5)]) * 2.0
    f = np.array([0.0, 0.0, 0.0]) + steep / np.linalg.norm(steep) * m * g
    assert fl.thrust_norm_from_force(f, steep, m, boost) == pytest.approx(0.5 * 0.1)
    # an axis pointing up never multiplies by more than 1
    assert fl.thrust_norm_from_force(up, np.array([0, 0, 5.0]), m, boost) == pytest.approx(0.5)
    assert fl.thrust_norm_from_force(-up, np.array([0, 0, 1.0]), m, sem) == 0.0
    assert fl.thrust_norm_from_force(10 * up, np.array([0, 0, 1.0]), m, sem) == 1.0


def test_tilt_of_any_length_axis_and_its_limits():
    assert fl.tilt_rad([0, 0, 7]) == 0.0
    assert fl.tilt_rad([0, 0, -0.5]) == pytest.approx(math.pi)
    assert fl.tilt_rad([3, 0, 3]) == pytest.approx(math.pi / 4)
    assert fl.tilt_rad([1, 2, 3]) == pytest.approx(math.acos(3 / math.sqrt(14)))
    assert fl.tilt_rad((0, 0, 1)) == 0.0          # a tuple of ints is an axis too


def test_params_encode_per_flavour_unless_told_otherwise():
    one = PX4.encode_param(1, 6)                 # PX4: int32 1 in the float's bytes
    assert one == pytest.approx(1.4e-45) and PX4.decode_param(one, 6) == 1
    assert ARDUPILOT.encode_param(1, 6) == 1.0 and ARDUPILOT.decode_param(1.0, 6) == 1
    assert PX4.encode_param(1, 6, bytewise=False) == 1.0
    assert ARDUPILOT.encode_param(1, 6, bytewise=True) == one
    assert PX4.decode_param(1.0, 6, bytewise=False) == 1
    assert PX4.encode_param(0.25, 9) == 0.25 and PX4.decode_param(0.25, 9) == 0.25
    # a small int type fills the rest of the float with zero bytes
    assert fl.encode_param_value(255, 1, True) == struct.unpack("<f", b"\xff\x00\x00\x00")[0]


def test_modes_both_ways_and_unknown_names():
    for f in (PX4, ARDUPILOT):
        for name in f.modes:
            custom, p2, p3 = f.encode_mode(name)
            assert f.decode_mode(custom) == name and (p2, p3) == tuple(map(float, f.modes[name]))
    assert PX4.decode_mode((4 << 16) | (9 << 24)) == f"UNKNOWN({(4 << 16) | (9 << 24)})"
    # outside AUTO the sub mode is not part of the mode (PX4 leaves it as it was)
    assert PX4.decode_mode((6 << 16) | (1 << 24)) == "OFFBOARD"
    assert PX4.decode_mode((5 << 16) | (1 << 24)) == "ACRO"
    with pytest.raises(ValueError) as e:
        PX4.encode_mode("hover")
    assert str(e.value) == ("px4: unknown mode 'hover'; known: " + ", ".join(sorted(PX4.modes)))
    with pytest.raises(UnknownFlavourError) as e:
        fl.get_flavour("inav")
    assert str(e.value) == "unknown flavour 'inav'; known: ['ardupilot', 'px4']"
    assert fl.get_flavour("PX4") is PX4
    assert math.isnan(PX4.takeoff_param7(10.0, None))


def test_attitude_lag_follows_the_autopilots_attitude_gains():
    """The safety layer's prior lag: PX4's tilt closes at 1/MC_*_P (the slower axis) behind
    its rate loop; ArduCopter's shaped target at ATC_INPUT_TC behind its tracking."""
    slow = PX4.check_semantics({**PX4_OK, "MC_ROLL_P": 4.0, "MC_PITCH_P": 8.0}, allow_set=False)
    assert slow.attitude_lag_s == pytest.approx(0.25 + 0.035)
    ap = ARDUPILOT.check_semantics({**AP_OK, "ATC_INPUT_TC": 0.3}, allow_set=False)
    assert ap.attitude_lag_s == pytest.approx(0.3 + 0.05)
    assert ARDUPILOT.check_semantics(AP_OK, allow_set=False).attitude_lag_s == \
        pytest.approx(0.15 + 0.05)
