"""The autopilots' inner-loop gains by parameter name (swarmctl/control/inner_loop.py).

Defaults are the autopilots' shipped ones (PX4 v1.14 mc_att_control / mc_rate_control
params, ArduCopter AC_AttitudeControl(_Multi)); a parameter is given in the autopilot's
own unit (PX4 rates in deg/s, ArduPilot accelerations in centidegrees/s^2, rates in deg/s)
and stored in SI.
"""
import math

import pytest

from swarmctl.control.inner_loop import (ARDU_PARAMS, AUTOPILOT_LAWS, PX4_PARAMS, ArduInnerGains,
                                         Px4InnerGains, inner_gains)


def test_the_laws_are_px4_and_ardupilot():
    assert AUTOPILOT_LAWS == ("px4", "ardupilot")


def test_no_parameters_give_the_shipped_defaults():
    """PX4: MC_ROLL_P 6.5, MC_YAW_WEIGHT 0.4, MC_ROLLRATE_MAX 220 deg/s; ArduCopter:
    ATC_INPUT_TC 0.15 s, ATC_ACCEL_R_MAX 110000 cdeg/s^2 = 1100 deg/s^2."""
    px4 = inner_gains("px4")
    assert px4 == Px4InnerGains() == inner_gains("px4", {})
    assert px4.att_p == (6.5, 6.5, 2.8) and px4.yaw_weight == 0.4
    assert px4.rate_max_radps[0] == pytest.approx(math.radians(220))
    ardu = inner_gains("ardupilot", None)
    assert ardu == ArduInnerGains()
    assert ardu.input_tc_s == 0.15
    assert ardu.accel_max_radps2[0] == pytest.approx(math.radians(1100))


def test_px4_parameters_in_deg_per_s_are_stored_in_rad_per_s():
    """MC_PITCHRATE_MAX = 180 deg/s -> pi rad/s on the pitch axis only; MC_YAWRATE_P =
    0.3 on the yaw axis; MC_YAW_WEIGHT a scalar."""
    g = inner_gains("px4", {"MC_PITCHRATE_MAX": 180, "MC_YAWRATE_P": "0.3", "MC_YAW_WEIGHT": 1.0})
    assert g.rate_max_radps == pytest.approx((math.radians(220), math.pi, math.radians(200)))
    assert g.rate_p == (0.15, 0.15, 0.3)
    assert g.yaw_weight == 1.0
    assert inner_gains("px4", {"IMU_DGYRO_CUTOFF": 40}).dgyro_cutoff_hz == 40.0
    assert inner_gains("px4", {"MC_RR_INT_LIM": 0.0}).int_lim == (0.0, 0.3, 0.3)


def test_ardupilot_parameters_in_centidegrees_are_stored_in_radians():
    """ATC_ACCEL_Y_MAX = 18000 cdeg/s^2 = 180 deg/s^2 = pi rad/s^2; ATC_RATE_R_MAX = 90 deg/s;
    ATC_RAT_PIT_FLTD = 10 Hz on the pitch axis; ATC_RAT_YAW_IMAX on yaw."""
    g = inner_gains("ardupilot", {"ATC_ACCEL_Y_MAX": 18000, "ATC_RATE_R_MAX": 90,
                                  "ATC_RAT_PIT_FLTD": 10, "ATC_RAT_YAW_IMAX": 0.25})
    assert g.accel_max_radps2[2] == pytest.approx(math.pi)
    assert g.accel_max_radps2[:2] == ArduInnerGains().accel_max_radps2[:2]
    assert g.rate_max_radps == pytest.approx((math.pi / 2, 0.0, 0.0))
    assert g.filt_d_hz == (20.0, 10.0, 0.0)
    assert g.imax == (0.5, 0.5, 0.25)


def test_parameter_names_are_case_insensitive():
    assert inner_gains("px4", {"mc_roll_p": 5}).att_p == (5.0, 6.5, 2.8)


def test_every_table_row_names_a_field_of_its_gains():
    """Each parameter sets the field it names, on its axis (a 1.0 stored as 1.0 * unit)."""
    for law, table in (("px4", PX4_PARAMS), ("ardupilot", ARDU_PARAMS)):
        for name, (field, axis, factor) in table.items():
            g = inner_gains(law, {name: 1.0})
            v = getattr(g, field)
            assert (v if axis is None else v[axis]) == pytest.approx(factor), name


def test_an_unknown_law_is_refused_naming_the_laws():
    with pytest.raises(ValueError, match=r"'pd' has no autopilot parameters \(one of px4, ardupilot\)"):
        inner_gains("pd")


def test_an_unknown_parameter_is_refused_naming_it():
    with pytest.raises(ValueError, match=r"att_params.MC_FOO: not a parameter of the px4 law "
                                         r"\(known: IMU_DGYRO_CUTOFF, MC_PITCHRATE_D"):
        inner_gains("px4", {"MC_FOO": 1})
    with pytest.raises(ValueError, match="not a parameter of the ardupilot law"):
        inner_gains("ardupilot", {"MC_ROLL_P": 1})


@pytest.mark.parametrize("raw", ["fast", None, [1]])
def test_a_value_that_is_not_a_number_is_refused(raw):
    with pytest.raises(ValueError, match=r"att_params.MC_ROLL_P: .* is not a number$"):
        inner_gains("px4", {"MC_ROLL_P": raw})


@pytest.mark.parametrize("name, raw, bound", [
    ("MC_ROLL_P", 0, "> 0"), ("MC_ROLL_P", -1, "> 0"), ("MC_ROLLRATE_K", 0.0, "> 0"),
    ("IMU_DGYRO_CUTOFF", 0, "> 0"), ("MC_ROLLRATE_I", -0.1, ">= 0"),
    ("MC_ROLLRATE_I", float("nan"), ">= 0"), ("MC_ROLLRATE_MAX", float("inf"), ">= 0"),
])
def test_out_of_range_values_are_refused_with_the_bound(name, raw, bound):
    """att_p, rate_k, input_tc_s, ang_p, dgyro_cutoff_hz must be > 0, the rest >= 0, all
    finite."""
    with pytest.raises(ValueError, match=rf"att_params.{name}: must be a finite number "
                                         rf"{bound}, got "):
        inner_gains("px4", {name: raw})


@pytest.mark.parametrize("name", ["ATC_INPUT_TC", "ATC_ANG_RLL_P"])
def test_ardupilot_positive_fields_refuse_zero(name):
    with pytest.raises(ValueError, match="> 0"):
        inner_gains("ardupilot", {name: 0})


def test_zero_is_allowed_where_the_field_may_be_zero():
    """A zero D gain or filter (0: no filter) is a valid setting."""
    assert inner_gains("px4", {"MC_ROLLRATE_D": 0}).rate_d == (0.0, 0.003, 0.0)
    assert inner_gains("ardupilot", {"ATC_RAT_RLL_FLTE": 0}).filt_e_hz == (0.0, 0.0, 2.5)
    assert inner_gains("px4", {"MC_YAW_WEIGHT": 0}).yaw_weight == 0.0


def test_yaw_weight_is_within_zero_one():
    assert inner_gains("px4", {"MC_YAW_WEIGHT": 1}).yaw_weight == 1.0
    with pytest.raises(ValueError, match=r"att_params.MC_YAW_WEIGHT: must be within \[0, 1\], "
                                         r"got 1.01"):
        inner_gains("px4", {"MC_YAW_WEIGHT": 1.01})
