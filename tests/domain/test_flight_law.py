"""Whether a config's law can fly a vehicle (swarmctl/domain/flight_law.py,
docs/paper-mapping.md item 38): the safety layer's paper mode, and a simulated attitude
loop slower than 5 /s, each one finding naming the fields and the vehicles."""
import math
from pathlib import Path

import pytest

from swarmctl import config
from swarmctl.domain.flight_law import (ATTITUDE_MIN_DECAY_PS, attitude_decay_ps,
                                        flight_law_problems)

PAPER = Path(__file__).resolve().parents[2] / "configs" / "paper.yaml"
PAPER_MODE = ("controller.safety.mode is paper: the law of (12) alone, without the barrier "
              "layer, keeps neither the links nor the separations nor the obstacle clearance "
              "under the airframe's thrust and tilt limits (flown through the bridge, "
              "configs/paper.yaml lost all 3 links); the agents keep only its floor and ceiling")


def _slow(kp, kd, rate, who):
    return (f"airframe.att_kp = {kp}, att_kd = {kd} ({who}): the simulated attitude loop "
            f"decays at {rate} /s, below 5 /s, too slow for the position law (the point-mass "
            f"model never flies it)")


def _cfg(*overrides):
    return config.load(PAPER, overrides=["obstacles=[]", *overrides])


@pytest.mark.parametrize("kp, kd, rate", [
    (2.0, 3.5, 1.75 - math.sqrt(1.0625)),   # the printed gains: over-damped, 0.719 /s
    (3.0, 4.0, 1.0),                        # roots -1, -3: the slower is 1 /s
    (24.0, 10.0, 4.0),                      # roots -4, -6
    (25.0, 10.0, 5.0),                      # critically damped: the double root -5
    (100.0, 4.0, 2.0),                      # under-damped: the real part kd / 2
    (400.0, 40.0, 20.0),                    # configs/paper-6dof.yaml: critically damped
])
def test_attitude_decay_is_the_slowest_root_of_the_pd_loop(kp, kd, rate):
    """e'' + kd e' + kp e = 0: roots -kd/2 +- sqrt(kd^2/4 - kp); the slowest decay is
    kd/2 - sqrt(kd^2/4 - kp) when real, else the real part kd/2."""
    assert attitude_decay_ps(kp, kd) == pytest.approx(rate, rel=1e-12)


def test_the_papers_mode_is_a_finding_on_any_vehicle():
    """controller.safety.mode: paper is reported for real and simulated vehicles alike; a
    real autopilot's attitude loop is its own (no attitude finding without ``simulated``)."""
    cfg = _cfg()
    assert flight_law_problems(cfg, simulated=False) == [PAPER_MODE]
    assert flight_law_problems(cfg, simulated=True) == [
        PAPER_MODE, _slow(2, 3.5, "0.72", "every vehicle")]


def test_no_finding_for_the_barrier_layer_and_a_fast_loop():
    """cbf with alpha5 = 400, alpha6 = 40 (20 /s): nothing to report; 5 /s exactly is enough."""
    assert flight_law_problems(_cfg("controller.safety.mode=cbf", "airframe.att_kp=400",
                                    "airframe.att_kd=40"), simulated=True) == []
    assert flight_law_problems(_cfg("controller.safety.mode=cbf", "airframe.att_kp=25",
                                    "airframe.att_kd=10"), simulated=True) == []
    assert ATTITUDE_MIN_DECAY_PS == 5.0


def test_slow_vehicles_are_named_once_per_airframe():
    """Vehicles 2 and 3 on their own airframe at 4 /s, vehicle 1 on the printed gains: one
    finding per gain set, naming its vehicles."""
    cfg = _cfg("controller.safety.mode=cbf",
               "vehicles.1.airframe={att_kp: 24, att_kd: 10, motor_tau_s: 0}",
               "vehicles.2.airframe={att_kp: 24, att_kd: 10, motor_tau_s: 0}")
    assert flight_law_problems(cfg, simulated=True) == [
        _slow(2, 3.5, "0.72", "vehicle 1"), _slow(24, 10, "4.00", "vehicles 2, 3")]
    assert flight_law_problems(cfg, simulated=False) == []


def test_a_vehicle_on_another_law_is_not_judged_by_the_pd_rate():
    """Only the pd law (30) has the decay e'' + alpha6 e' + alpha5 e = 0: finite_time
    airframes with the printed gains are not reported (the law is one per swarm)."""
    cfg = _cfg("controller.safety.mode=cbf", "airframe.att_law=finite_time")
    assert flight_law_problems(cfg, simulated=True) == []
