"""The actuation lag of an airframe (swarmctl/domain/actuation.py): the roll axis' tilt
transfer function of each law, coefficient by coefficient from the module's formulas, and
the FOPDT matched to its first two cumulants, with small gains worked by hand."""
import math
from types import SimpleNamespace

import pytest

from swarmctl.config import AirframeCfg
from swarmctl.domain.actuation import ActuationLag, actuation_lag, tilt_transfer


def _px4(**params):
    # roll axis: b = torque_max / J = 1.0 / 0.5 = 2 rad/s^2 per unit command (pitch: 3 / 0.7)
    return AirframeCfg(att_law="px4", torque_max_nm=(1.0, 3.0, 1.0), inertia_kgm2=(0.5, 0.7, 0.5),
                       motor_tau_s=0.05, att_params=params)


def _ardu(**params):
    # b = 1: torque_max equal to the inertia
    return AirframeCfg(att_law="ardupilot", torque_max_nm=(0.5, 0.5, 0.5),
                       inertia_kgm2=(0.5, 0.5, 0.5), motor_tau_s=0.0, att_params=params)


ARDU_GAINS = dict(ATC_ANG_RLL_P=2.0, ATC_RAT_RLL_P=0.5, ATC_RAT_RLL_I=0.25, ATC_RAT_RLL_D=0.1,
                  ATC_INPUT_TC=0.2)


@pytest.mark.parametrize("law", ["pd", "finite_time"])
def test_pd_tilt_is_the_second_order_loop(law):
    """(30): G = a5 / (s^2 + a6 s + a5); finite_time by its linear (pd) part."""
    assert tilt_transfer(AirframeCfg(att_law=law, att_kp=3.0, att_kd=4.5)) == \
        ([3.0], [3.0, 4.5, 1.0])


def test_px4_tilt_transfer_coefficients():
    """kp = 4, rate P, I, D = 0.1, 0.1, 0.01 times K = 2 (0.2, 0.2, 0.02), b = 2, tau_m =
    0.05: N = [kp b I, kp b P] = [1.6, 1.6]; D = [kp b I, b (I + kp P), b P, 1 + b D, tau_m]
    = [1.6, 2.0, 0.4, 1.04, 0.05]."""
    num, den = tilt_transfer(_px4(MC_ROLL_P=4.0, MC_ROLLRATE_P=0.1, MC_ROLLRATE_I=0.1,
                                  MC_ROLLRATE_D=0.01, MC_ROLLRATE_K=2.0))
    assert num == pytest.approx([1.6, 1.6])
    assert den == pytest.approx([1.6, 2.0, 0.4, 1.04, 0.05])


def test_px4_lag_is_one_over_roll_p_without_dead_time():
    """The cumulants of that G: T = d1/d0 - n1/n0 = 1.25 - 1 = 0.25 s = 1 / kp, sigma^2 =
    (0 - 1) - (2 * 0.25 - 1.25^2) = 0.0625: tau 0.25 s, no dead time (for every PX4 gain set
    sigma = T = 1/kp); the rate limit is MC_ROLLRATE_MAX, the thrust lag the motors'."""
    lag = actuation_lag(_px4(MC_ROLL_P=4.0, MC_ROLLRATE_P=0.1, MC_ROLLRATE_I=0.1,
                             MC_ROLLRATE_D=0.01, MC_ROLLRATE_K=2.0, MC_ROLLRATE_MAX=90.0))
    assert lag.tau_s == pytest.approx(0.25) and lag.dead_time_s == pytest.approx(0.0, abs=1e-12)
    assert lag.tilt_delay_s == pytest.approx(0.25)
    assert lag.rate_max_radps == pytest.approx(math.pi / 2)
    assert lag.thrust_tau_s == 0.05 and lag.lookahead_s == pytest.approx(0.25)


def test_ardupilot_tilt_transfer_without_the_target_filter():
    """kp = 2, P, I, D = 0.5, 0.25, 0.1, b = 1, tc = 0.2, FLTT 0 (no filter):
    N_R = [0.25, 0.5, 0.1], D_R = [0.25, 0.5, 1.1]; N = N_R (kp + s) = [0.5, 1.25, 0.7, 0.1];
    D = (1 + tc s)(s D_R + kp N_R) = (1 + 0.2 s)[0.5, 1.25, 0.7, 1.1]
    = [0.5, 1.35, 0.95, 1.24, 0.22]."""
    num, den = tilt_transfer(_ardu(**ARDU_GAINS, ATC_RAT_RLL_FLTT=0.0))
    assert num == pytest.approx([0.5, 1.25, 0.7, 0.1])
    assert list(den)[:5] == pytest.approx([0.5, 1.35, 0.95, 1.24, 0.22])
    assert all(abs(c) < 1e-15 for c in list(den)[5:])


def test_ardupilot_lag_is_its_input_tc():
    """That G: T = 1.35/0.5 - 1.25/0.5 = 0.2 s = tc; sigma^2 = (2.8 - 6.25) - (3.8 - 7.29)
    = 0.04: tau 0.2 s, no dead time; no ATC_RATE_R_MAX (0): no rate limit; no motor lag."""
    lag = actuation_lag(_ardu(**ARDU_GAINS, ATC_RAT_RLL_FLTT=0.0))
    assert lag.tau_s == pytest.approx(0.2) and lag.dead_time_s == pytest.approx(0.0, abs=1e-12)
    assert lag.rate_max_radps is None and lag.thrust_tau_s == 0.0


@pytest.mark.parametrize("fltt_hz, tau_t", [(5.0 / math.pi, 0.1), (0.5, 1.0 / math.pi)])
def test_ardupilot_target_filter_adds_its_lag_to_the_rate_loop(fltt_hz, tau_t):
    """FLTT = f: tau_T = 1 / (2 pi f) (0.1 s at 5/pi Hz, 1/pi s at 0.5 Hz); D_R = (1 + tau_T s)
    [0.25, 0.5, 1.1]; D = (1 + 0.2 s)[0.5, 1.25, 0.7 + 0.25 tau_T, 1.1 + 0.5 tau_T, 1.1 tau_T]
    = [0.5, 1.35, 0.95 + 0.25 tau_T, 1.24 + 0.55 tau_T, 0.22 + 1.2 tau_T, 0.22 tau_T]. Its
    sigma^2 = (2.8 - 6.25) - (3.8 + tau_T - 7.29) = 0.04 - tau_T < 0: no spread, all of
    T = 0.2 s is dead time. ATC_RATE_R_MAX 30 deg/s is pi/6 rad/s."""
    af = _ardu(**ARDU_GAINS, ATC_RAT_RLL_FLTT=fltt_hz, ATC_RATE_R_MAX=30.0)
    num, den = tilt_transfer(af)
    assert num == pytest.approx([0.5, 1.25, 0.7, 0.1])
    assert den == pytest.approx([0.5, 1.35, 0.95 + 0.25 * tau_t, 1.24 + 0.55 * tau_t,
                                 0.22 + 1.2 * tau_t, 0.22 * tau_t])
    lag = actuation_lag(af)
    assert lag.tau_s == 0.0 and lag.dead_time_s == pytest.approx(0.2)
    assert lag.rate_max_radps == pytest.approx(math.pi / 6)


def test_pd_lag_of_an_under_damped_loop_is_dead_time():
    """a5 = 100, a6 = 4: T = a6/a5 = 0.04 s, sigma^2 = a6^2/a5^2 - 2/a5 = 0.0016 - 0.02 < 0:
    tau 0, dead time 0.04 s; a5 = 400, a6 = 40: T = 0.1 s, sigma = sqrt(0.005), dead time
    0.1 - sqrt(0.005)."""
    lag = actuation_lag(AirframeCfg(att_kp=100.0, att_kd=4.0, motor_tau_s=0.0))
    assert lag.tau_s == 0.0 and lag.dead_time_s == pytest.approx(0.04)
    lag = actuation_lag(AirframeCfg(att_kp=400.0, att_kd=40.0, motor_tau_s=0.0))
    assert lag.tau_s == pytest.approx(math.sqrt(0.005))
    assert lag.dead_time_s == pytest.approx(0.1 - math.sqrt(0.005))
    assert isinstance(lag.tau_s, float) and isinstance(lag.dead_time_s, float)


def test_lookahead_is_the_longer_of_tilt_and_thrust():
    """max(dead time + tau, motor lag): 0.1 s of tilt against 0.02 s or 0.5 s of motor."""
    assert actuation_lag(AirframeCfg(att_kp=400.0, att_kd=40.0, motor_tau_s=0.02)) \
        .lookahead_s == pytest.approx(0.1)
    assert actuation_lag(AirframeCfg(att_kp=400.0, att_kd=40.0, motor_tau_s=0.5)) \
        .lookahead_s == 0.5
    lag = ActuationLag(tau_s=0.03, dead_time_s=0.05, thrust_tau_s=0.07, rate_max_radps=None)
    assert lag.tilt_delay_s == pytest.approx(0.08) and lag.lookahead_s == pytest.approx(0.08)


def test_a_law_without_a_transfer_function_is_refused():
    af = SimpleNamespace(att_law="other", inner_gains=lambda: None,
                         torque_max_nm=(1.0, 1.0, 1.0), inertia_kgm2=(1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="att_law 'other': no transfer function"):
        tilt_transfer(af)
