"""Airframe presets expand to their simulator's parameters, explicit keys override them,
and the actuation lag an agent sizes its lookahead with follows from the law's gains."""
import math

from pathlib import Path

import pytest
import yaml

from swarmctl import config
from swarmctl.config import AirframeCfg
from swarmctl.domain.actuation import actuation_lag

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper-6dof.yaml"


def _tree() -> dict:
    return yaml.safe_load(PAPER.read_text())


def test_px4_sih_preset_is_the_sih_quad():
    """sih_params.c: SIH_MASS 1 kg, SIH_IXX/IYY/IZZ 0.025/0.025/0.030, 4 x SIH_T_MAX 5 N,
    SIH_T_TAU 0.05 s, SIH_KDV 1; full roll = 4 (sqrt 2 / 2) SIH_L_ROLL SIH_T_MAX."""
    af = AirframeCfg.model_validate("px4-sih")
    assert af.att_law == "px4" and af.mass_kg == 1.0
    assert af.inertia_kgm2 == (0.025, 0.025, 0.030)
    assert af.thrust_max_mg * af.mass_kg * 9.81 == pytest.approx(20.0)
    assert af.hover_thrust == pytest.approx(9.81 / 20.0)
    assert af.motor_tau_s == 0.05 and af.drag_nspm == (1.0, 1.0, 1.0)
    assert af.torque_max_nm[0] == pytest.approx(2 * math.sqrt(2) * 0.2 * 5.0)
    assert af.inner_gains().att_p == (4.0, 4.0, 2.8)     # what the SIH build reports


def test_arducopter_sitl_preset_is_the_sitl_default_frame():
    """SIM_Frame.h: mass 3 kg, diagonal 0.35 m (inertia from 50 % of the mass on a ring),
    hoverThrOut 0.39; ANGLE_MAX 30 deg; ATC_INPUT_TC 0.15 s."""
    af = AirframeCfg.model_validate("arducopter-sitl")
    assert af.att_law == "ardupilot" and af.mass_kg == 3.0
    assert af.inertia_kgm2[0] == pytest.approx(3.0 * 0.25 * 0.175 ** 2)
    assert af.hover_thrust == 0.39 and af.thrust_max_mg == pytest.approx(1 / 0.39)
    assert af.tilt_max_deg == 30.0
    assert af.inner_gains().input_tc_s == 0.15


def test_explicit_keys_override_a_preset():
    af = AirframeCfg.model_validate({"preset": "px4-sih", "mass_kg": 1.2,
                                     "att_params": {"MC_ROLL_P": 5.0, "MC_ROLLRATE_MAX": 180}})
    assert af.mass_kg == 1.2 and af.inertia_kgm2 == (0.025, 0.025, 0.030)
    g = af.inner_gains()
    assert g.att_p[0] == 5.0 and g.rate_max_radps[0] == pytest.approx(math.radians(180))


def test_a_preset_in_a_scenario_with_set_overrides():
    tree = _tree()
    tree["airframe"] = "arducopter-sitl"
    cfg = config.from_tree(tree, overrides=["airframe.mass_kg=2.5",
                                            "airframe.att_params.ATC_INPUT_TC=0.2"])
    assert cfg.airframe.preset == "arducopter-sitl" and cfg.airframe.mass_kg == 2.5
    assert cfg.airframe.inner_gains().input_tc_s == 0.2
    tree = _tree()                 # per vehicle, beside the paper's law (both with lag, limits)
    tree["vehicles"][0]["airframe"] = "px4-sih"
    cfg = config.from_tree(tree, overrides=["airframe.torque_max_nm=[2.0, 2.0, 0.5]"])
    assert [cfg.airframe_of(v).att_law for v in cfg.vehicles] == ["px4", "pd", "pd"]


@pytest.mark.parametrize("airframe, field", [
    ("px5-sih", "preset"),
    ({"preset": "px4-sih", "att_params": {"MC_ROLL_Q": 1.0}}, "MC_ROLL_Q"),
    ({"preset": "px4-sih", "att_params": {"MC_ROLL_P": -1.0}}, "MC_ROLL_P"),
    ({"att_params": {"MC_ROLL_P": 6.5}}, "att_params"),
    ({"att_law": "ardupilot"}, "torque_max_nm"),
])
def test_bad_airframes_are_refused_naming_the_field(airframe, field):
    tree = _tree()
    tree["airframe"] = airframe
    with pytest.raises(config.ConfigError, match=field):
        config.from_tree(tree)


def test_no_preset_is_todays_airframe():
    assert AirframeCfg() == AirframeCfg.model_validate({"preset": "paper"}).model_copy(
        update={"preset": None})


def test_lag_of_the_paper_pd_law_is_its_ramp_lag():
    """(30) with alpha5, alpha6: G = a5 / (s^2 + a6 s + a5), mean delay a6 / a5 and
    variance a6^2 / a5^2 - 2 / a5."""
    lag = actuation_lag(AirframeCfg(att_kp=400.0, att_kd=40.0, motor_tau_s=0.02))
    assert lag.tilt_delay_s == pytest.approx(40.0 / 400.0)
    assert lag.tau_s == pytest.approx(math.sqrt(0.01 - 2 / 400.0))
    assert lag.thrust_tau_s == 0.02 and lag.rate_max_radps is None


def test_lag_of_px4_is_one_over_roll_p_and_of_ardupilot_its_input_tc():
    px4 = actuation_lag(AirframeCfg.model_validate({"preset": "px4-sih",
                                                    "att_params": {"MC_ROLL_P": 5.0}}))
    assert px4.tilt_delay_s == pytest.approx(1 / 5.0)
    assert px4.thrust_tau_s == 0.05 and px4.rate_max_radps == pytest.approx(math.radians(220))
    ardu = actuation_lag(AirframeCfg.model_validate({"preset": "arducopter-sitl",
                                                     "att_params": {"ATC_INPUT_TC": 0.25}}))
    assert ardu.tilt_delay_s == pytest.approx(0.25)
    assert 0 < ardu.tau_s < 0.25 and ardu.lookahead_s == pytest.approx(0.25)
