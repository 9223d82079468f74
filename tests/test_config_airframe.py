"""The airframe section's presets and rules (swarmctl/config/airframe.py), every preset
parameter from its simulator's defaults (docs/bridge.md, "Airframe presets"), worked out."""
import math
import re

import pytest
from pydantic import ValidationError

from swarmctl.config import AirframeCfg

G = 9.81


def test_px4_sih_preset_every_parameter():
    """sih_params.c: 1 kg; J = diag(0.025, 0.025, 0.030); SIH_KDV 1; 4 x SIH_T_MAX 5 N = 20 N
    = 2.039 m g, hover 9.81 / 20; SIH_T_TAU 0.05 s; full roll / pitch 4 (sqrt 2 / 2) 0.2 m
    5 N = 2.83 N m, full yaw 4 SIH_Q_MAX 0.1 = 0.4 N m; PX4's loops with MC_ROLL_P =
    MC_PITCH_P = 4."""
    af = AirframeCfg.model_validate("px4-sih")
    assert af.preset == "px4-sih" and af.mass_kg == 1.0
    assert af.inertia_kgm2 == (0.025, 0.025, 0.030) and af.drag_nspm == (1.0, 1.0, 1.0)
    assert af.thrust_max_mg == pytest.approx(20.0 / G) and af.hover_thrust == pytest.approx(G / 20)
    assert af.motor_tau_s == 0.05
    assert af.torque_max_nm == pytest.approx((2 * math.sqrt(2), 2 * math.sqrt(2), 0.4))
    assert af.att_law == "px4" and af.att_params == {"MC_ROLL_P": 4.0, "MC_PITCH_P": 4.0}
    assert af.tilt_max_deg == 35.0 and af.thrust_min_mg == 0.05     # the defaults


def test_arducopter_sitl_preset_every_parameter():
    """SIM_Frame: 3 kg, diagonal 0.35 m, hover throttle 0.39: a rotor's full thrust 3 g /
    (4 0.39) = 18.865 N at an arm of 0.35 sin 45 = 0.2475 m; J from half the mass on a ring of
    0.175 m: (0.02297, 0.02297, 0.04594); drag m g tan 45 / 15.08 = 1.9516 N s/m; full roll
    4 0.5 18.865 0.2475 = 9.338 N m, yaw 4 0.5 0.05 0.35 2 (3 g / 4) = 0.5150 N m; no motor
    lag; ANGLE_MAX 30 deg."""
    af = AirframeCfg.model_validate("arducopter-sitl")
    rotor = 3 * G / (4 * 0.39)
    arm = 0.35 * math.sin(math.radians(45))
    assert af.preset == "arducopter-sitl" and af.mass_kg == 3.0
    assert af.inertia_kgm2 == pytest.approx((3 * 0.25 * 0.175 ** 2, 3 * 0.25 * 0.175 ** 2,
                                             3 * 0.5 * 0.175 ** 2))
    assert af.drag_nspm == pytest.approx((3 * G / 15.08,) * 3)
    assert af.thrust_max_mg == pytest.approx(1 / 0.39) and af.hover_thrust == 0.39
    assert af.motor_tau_s == 0.0 and af.tilt_max_deg == 30.0 and af.att_law == "ardupilot"
    assert af.torque_max_nm == pytest.approx((2 * rotor * arm, 2 * rotor * arm,
                                              0.07 * 3 * G / 4))
    assert af.torque_max_nm[0] == pytest.approx(9.338, abs=1e-3)
    assert af.torque_max_nm[2] == pytest.approx(0.5150, abs=1e-4)
    assert af.att_params == {}


def test_the_paper_preset_is_the_defaults():
    assert AirframeCfg.model_validate({"preset": "paper", "mass_kg": 0.7}) == \
        AirframeCfg(preset="paper", mass_kg=0.7)
    assert AirframeCfg.model_validate({"preset": None, "mass_kg": 0.7}) == AirframeCfg(mass_kg=0.7)


def test_an_unknown_preset_is_refused_listing_the_presets():
    with pytest.raises(ValidationError, match=re.escape(
            "preset 'px5-sih': not an airframe preset (one of paper, px4-sih, arducopter-sitl)")):
        AirframeCfg.model_validate({"preset": "px5-sih"})


@pytest.mark.parametrize("inertia", [(0.0, 0.002, 0.0025), (0.003, -0.1, 0.0025),
                                     (0.003, 0.002, 0.0)])
def test_every_inertia_must_be_positive(inertia):
    with pytest.raises(ValidationError, match="inertia must be positive"):
        AirframeCfg(inertia_kgm2=inertia)
    AirframeCfg(inertia_kgm2=(1e-6, 1e-6, 1e-6))


def test_law_parameters_belong_to_an_autopilot_law():
    """The px4 / ardupilot laws need the torque at full command; the paper's laws take no
    att_params; an autopilot parameter is checked by name."""
    with pytest.raises(ValidationError, match=re.escape(
            "att_law px4 needs torque_max_nm (the torque at full command)")):
        AirframeCfg(att_law="px4")
    with pytest.raises(ValidationError, match=re.escape(
            "att_law ardupilot needs torque_max_nm")):
        AirframeCfg(att_law="ardupilot")
    with pytest.raises(ValidationError, match=re.escape(
            "att_params: att_law finite_time takes none (only px4 / ardupilot)")):
        AirframeCfg(att_law="finite_time", att_params={"MC_ROLL_P": 5.0})
    with pytest.raises(ValidationError, match="MC_ROLL_Q"):
        AirframeCfg(att_law="px4", torque_max_nm=(1, 1, 1), att_params={"MC_ROLL_Q": 5.0})
    af = AirframeCfg(att_law="px4", torque_max_nm=(1, 1, 1), att_params={"MC_ROLL_P": 5.0})
    assert af.inner_gains().att_p[0] == 5.0
    assert AirframeCfg().inner_gains() is None
    assert AirframeCfg(att_law="ardupilot", torque_max_nm=(1, 1, 1)).inner_gains().input_tc_s == 0.15
