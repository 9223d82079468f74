"""The emulated autopilots' mode programs (``Flavour.behaviour``), branch by branch: what
each mode demands of the vehicle every frame, with which speed limits, and when it
switches mode or says something. Pure: a stand-in vehicle that records the demands.

PX4 (v1.14): OFFBOARD flies the attitude target while the offboard signal is younger
than COM_OF_LOSS_T, then fails over to COM_OBL_RC_ACT's mode; AUTO.TAKEOFF climbs at
MPC_TKO_SPEED and loiters from NAV_MC_ALT_RAD below the take-off height on, holding
that height; AUTO.LAND descends at the gradual land speed; any other mode holds,
climbing and descending at most at MPC_Z_VEL_MAX_UP / _DN. ArduCopter (4.5): GUIDED
finishes a take-off at WPNAV_SPEED_UP / _DN (then holds where the climb began, at the
take-off altitude), flies the newer of a position and an attitude target (an attitude
target from before the mode is not one), levels after GUID_TIMEOUT without one (said
once), takes the thrust as thrust with GUID_OPTIONS bit 3 or as a climb rate without;
a landed vehicle whose target does not climb idles; LAND descends at LAND_SPEED; other
modes hold."""
import numpy as np
import pytest

from sitl_bridge import autopilot_control as ac
from sitl_bridge import flavours as fl

PX4, AP = fl.FLAVOURS["px4"], fl.FLAVOURS["ardupilot"]
Q = (0.9, 0.1, -0.2, 0.3)           # an attitude target's quaternion (NED FRD), as sent
PX4_PARAMS = {"COM_OF_LOSS_T": 0.5, "COM_OBL_RC_ACT": 3, "MPC_TKO_SPEED": 1.7,
              "MPC_Z_VEL_MAX_UP": 3.3, "MPC_Z_VEL_MAX_DN": 1.1, "MPC_LAND_SPEED": 0.7,
              "MPC_Z_V_AUTO_DN": 1.4, "MPC_LAND_ALT1": 10.0, "MPC_LAND_ALT2": 5.0,
              "NAV_MC_ALT_RAD": 0.8}
AP_PARAMS = {"WPNAV_SPEED_UP": 270.0, "WPNAV_SPEED_DN": 130.0, "GUID_TIMEOUT": 3.0,
             "GUID_OPTIONS": 0, "ATC_ANGLE_BOOST": 1, "LAND_SPEED": 60,
             "PILOT_SPEED_UP": 250.0, "PILOT_SPEED_DN": 150.0}


class Vehicle:
    """The fields and calls a mode program uses; the calls it makes are recorded."""

    def __init__(self, mode, params, **kw):
        self.mode, self.params = mode, dict(params)
        self.demand, self.index = ac.DemandArrays.zeros(1), 0
        self.demand.kind[0] = -1                     # so that "left as it was" shows
        self.armed, self.landed, self.age_s = True, False, 0.0
        self.target = self.position_target = None
        self.takeoff_z_enu_m, self.mode_since_s, self.guided_timed_out = None, 0.0, False
        self.p_enu_m = np.array([1.0, 2.0, 20.0])
        self.home_enu_m = np.zeros(3)
        self.hold_p_enu_m = np.array([3.0, 4.0, 21.0])
        self.hold_yaw_enu_rad = 0.25
        self.calls = []
        self.__dict__.update(kw)

    def setpoint_age_s(self):
        return self.age_s

    def demand_position(self, p, up, dn):
        self.calls.append(("position", tuple(float(x) for x in p), up, dn))

    def demand_land(self, speed):
        self.calls.append(("land", speed))

    def demand_hold(self, up, dn):
        self.calls.append(("hold", up, dn))

    def set_mode(self, mode, t_s=None):
        self.calls.append(("mode", mode, t_s))
        self.mode = mode

    def failsafe(self, mode, text):
        self.calls.append(("failsafe", mode, text))
        self.mode = mode

    def statustext(self, severity, text, key=None):
        self.calls.append(("text", severity, text))

    def hold_here(self):
        self.calls.append(("hold_here",))


class _Target:
    def __init__(self, q, throttle, t_rx_s):
        self.q_ned_frd, self.throttle, self.t_rx_s = q, throttle, t_rx_s


class _PositionTarget:
    def __init__(self, p, yaw, t_rx_s):
        self.p_enu_m, self.yaw_enu_rad, self.t_rx_s = np.array(p, float), yaw, t_rx_s


# ------------------------------------------------------------------------- PX4
@pytest.mark.parametrize("flavour,params", [(PX4, PX4_PARAMS), (AP, AP_PARAMS)])
def test_a_disarmed_vehicle_idles_whatever_its_mode(flavour, params):
    for mode in flavour.modes:
        v = Vehicle(mode, params, armed=False, target=_Target(Q, 0.9, 10.0))
        flavour.behaviour(v, 10.0)
        assert v.demand.kind[0] == ac.IDLE and v.calls == []


def test_px4_offboard_flies_the_target_while_the_signal_is_fresh():
    v = Vehicle("OFFBOARD", PX4_PARAMS, target=_Target(Q, 0.62, 10.0), age_s=0.49)
    v.demand.boost[0] = True
    PX4.behaviour(v, 10.0)
    d = v.demand
    assert d.kind[0] == ac.ATT_THRUST and tuple(d.q_target_ned_frd[0]) == pytest.approx(Q)
    assert d.throttle[0] == pytest.approx(0.62) and not d.boost[0] and v.calls == []


@pytest.mark.parametrize("action,mode", [(0, "POSCTL"), (1, "ALTCTL"), (3, "AUTO.LOITER"),
                                         (4, "AUTO.LAND"), (5, "AUTO.LOITER"),
                                         (2, "AUTO.LOITER"), (7, "AUTO.LOITER")])
def test_px4_offboard_signal_lost_fails_over_to_com_obl_rc_act(action, mode):
    """At COM_OF_LOSS_T of silence (not before) the failsafe takes COM_OBL_RC_ACT's mode
    (an action without a mode here: AUTO.LOITER) and that mode's program flies the frame."""
    v = Vehicle("OFFBOARD", {**PX4_PARAMS, "COM_OBL_RC_ACT": action},
                target=_Target(Q, 0.62, 10.0), age_s=0.5)
    PX4.behaviour(v, 10.0)
    text = "Failsafe activated: offboard signal lost, " + mode
    then = ("land", pytest.approx(1.4)) if mode == "AUTO.LAND" else ("hold", 3.3, 1.1)
    assert v.calls == [("failsafe", mode, text), then]
    assert v.demand.kind[0] == -1


def test_px4_offboard_without_any_target_fails_over():
    v = Vehicle("OFFBOARD", PX4_PARAMS)
    PX4.behaviour(v, 10.0)
    assert v.calls[0] == ("failsafe", "AUTO.LOITER",
                          "Failsafe activated: offboard signal lost, AUTO.LOITER")


def test_px4_takeoff_climbs_at_mpc_tko_speed_and_loiters_from_nav_mc_alt_rad_below():
    """MissionBlock: a multicopter's take-off is reached once above the take-off
    altitude less NAV_MC_ALT_RAD (half the take-off height when that is lower); the
    loiter then holds the take-off's setpoint, so the climb goes on in AUTO.LOITER."""
    for z in (20.0 - 0.8, 19.19):                       # not yet above the acceptance
        v = Vehicle("AUTO.TAKEOFF", PX4_PARAMS, takeoff_z_enu_m=20.0,
                    p_enu_m=np.array([1.0, 2.0, z]))
        PX4.behaviour(v, 10.0)
        assert v.calls == [("position", (3.0, 4.0, 20.0), 1.7, 1.1)], z
    for z in (19.21, 20.5):                             # above it (an overshoot too)
        v = Vehicle("AUTO.TAKEOFF", PX4_PARAMS, takeoff_z_enu_m=20.0,
                    p_enu_m=np.array([1.0, 2.0, z]))
        PX4.behaviour(v, 12.5)
        assert v.calls == [("mode", "AUTO.LOITER", 12.5), ("hold", 3.3, 1.1)], z
        assert v.hold_p_enu_m.tolist() == [3.0, 4.0, 20.0]
    low = dict(takeoff_z_enu_m=0.6, home_enu_m=np.zeros(3))    # 0.6 m: accepted at half
    v = Vehicle("AUTO.TAKEOFF", PX4_PARAMS, p_enu_m=np.array([1.0, 2.0, 0.3]), **low)
    PX4.behaviour(v, 10.0)
    assert v.calls[0][0] == "position"
    v = Vehicle("AUTO.TAKEOFF", PX4_PARAMS, p_enu_m=np.array([1.0, 2.0, 0.31]), **low)
    PX4.behaviour(v, 10.0)
    assert v.calls[0] == ("mode", "AUTO.LOITER", 10.0)
    assert PX4.takeoff_acceptance_m(Vehicle("AUTO.TAKEOFF", PX4_PARAMS, takeoff_z_enu_m=10.6,
                                            home_enu_m=np.array([0.0, 0.0, 10.0]))) == \
        pytest.approx(0.3)                              # the height is above home
    for height, rad in ((0.8, 0.8), (0.0, 0.8), (-1.0, 0.8), (0.79, 0.395)):
        assert PX4.takeoff_acceptance_m(Vehicle("AUTO.TAKEOFF", PX4_PARAMS,
                                                takeoff_z_enu_m=height)) == pytest.approx(rad)
    v = Vehicle("AUTO.TAKEOFF", {**PX4_PARAMS, "NAV_MC_ALT_RAD": 0.2}, takeoff_z_enu_m=20.0,
                p_enu_m=np.array([1.0, 2.0, 19.5]))
    PX4.behaviour(v, 10.0)                              # the parameter is read
    assert v.calls[0][0] == "position"


def test_px4_land_descends_at_the_gradual_land_speed():
    v = Vehicle("AUTO.LAND", PX4_PARAMS, p_enu_m=np.array([0.0, 0.0, 7.5]))  # half way
    PX4.behaviour(v, 10.0)
    assert v.calls == [("land", pytest.approx(0.7 + (1.4 - 0.7) * 0.5))]


@pytest.mark.parametrize("mode", ["AUTO.LOITER", "POSCTL", "ALTCTL"])
def test_px4_other_modes_hold_at_the_vertical_speed_limits(mode):
    v = Vehicle(mode, PX4_PARAMS, target=_Target(Q, 0.9, 10.0))
    PX4.behaviour(v, 10.0)
    assert v.calls == [("hold", 3.3, 1.1)]


# ------------------------------------------------------------------- ArduCopter
UP, DN = 2.7, 1.3          # WPNAV_SPEED_UP / _DN in m/s


@pytest.mark.parametrize("mode", ["GUIDED", "GUIDED_NOGPS"])
def test_arducopter_guided_finishes_its_takeoff_first(mode):
    v = Vehicle(mode, AP_PARAMS, takeoff_z_enu_m=20.16, target=_Target(Q, 0.9, 10.0))
    AP.behaviour(v, 10.0)
    assert v.calls == [("position", (3.0, 4.0, 20.16), UP, DN)]
    assert v.takeoff_z_enu_m == 20.16
    v = Vehicle(mode, AP_PARAMS, takeoff_z_enu_m=19.86, target=_Target(Q, 0.5, 10.0))
    AP.behaviour(v, 10.0)          # arrived: the target flies from this frame on
    assert v.calls == [] and v.takeoff_z_enu_m is None
    assert v.demand.kind[0] == ac.ATT_CLIMB
    v = Vehicle(mode, AP_PARAMS, takeoff_z_enu_m=19.86)
    AP.behaviour(v, 10.0)          # without one: held where the climb began, at its height
    assert v.hold_p_enu_m.tolist() == [3.0, 4.0, 19.86] and v.calls == [("hold", UP, DN)]
    v = Vehicle(mode, AP_PARAMS, takeoff_z_enu_m=0.15, p_enu_m=np.zeros(3))   # 0.15 m
    AP.behaviour(v, 10.0)
    assert v.calls == [("position", (3.0, 4.0, 0.15), UP, DN)]


def test_arducopter_guided_flies_the_newer_of_position_and_attitude_target():
    pt = _PositionTarget((5.0, 6.0, 25.0), 1.2, 10.0)
    v = Vehicle("GUIDED", AP_PARAMS, position_target=pt, target=_Target(Q, 0.9, 10.0))
    AP.behaviour(v, 10.5)                       # the same time: the position target
    assert v.calls == [("position", (5.0, 6.0, 25.0), UP, DN)]
    assert v.demand.yaw_target_enu_rad[0] == pytest.approx(1.2)
    v = Vehicle("GUIDED", AP_PARAMS, position_target=pt, target=_Target(Q, 0.9, 10.01))
    AP.behaviour(v, 10.5)                       # an attitude target after it wins
    assert v.calls == [] and v.demand.kind[0] == ac.ATT_CLIMB
    v = Vehicle("GUIDED", AP_PARAMS, position_target=_PositionTarget((5.0, 6.0, 25.0), None, 9.0),
                target=_Target(Q, 0.9, 10.0), mode_since_s=10.5)
    v.demand.yaw_target_enu_rad[0] = 0.7
    AP.behaviour(v, 11.0)       # the attitude target is from before the mode: not one
    assert v.calls == [("position", (5.0, 6.0, 25.0), UP, DN)]
    assert v.demand.yaw_target_enu_rad[0] == 0.7    # no yaw given: the hold's own
    v = Vehicle("GUIDED", AP_PARAMS, position_target=pt, landed=True)
    AP.behaviour(v, 10.5)       # GUIDED does not take off on a position target
    assert v.calls == [] and v.demand.kind[0] == ac.IDLE


def test_arducopter_guided_levels_after_guid_timeout_and_says_so_once():
    v = Vehicle("GUIDED", AP_PARAMS, target=_Target(Q, 0.8, 10.0))
    AP.behaviour(v, 13.0)                       # exactly GUID_TIMEOUT: still flown
    assert v.calls == [] and v.demand.kind[0] == ac.ATT_CLIMB
    assert v.demand.climb_mps[0] == pytest.approx((0.8 - 0.5) * 2 * UP)
    v.demand.level[0] = False
    AP.behaviour(v, 13.01)
    d = v.demand
    assert v.calls == [("text", 4, "Guided: attitude target timeout, levelling")]
    assert v.guided_timed_out and d.kind[0] == ac.ATT_CLIMB and d.level[0]
    assert d.climb_mps[0] == 0.0 and tuple(d.q_target_ned_frd[0]) == pytest.approx(Q)
    AP.behaviour(v, 14.0)
    assert len(v.calls) == 1                    # said once


def test_arducopter_guided_thrust_as_thrust_with_guid_options_bit_3():
    for boost in (0, 1):
        v = Vehicle("GUIDED", {**AP_PARAMS, "GUID_OPTIONS": 8 | 1, "ATC_ANGLE_BOOST": boost},
                    target=_Target(Q, 0.37, 10.0))
        AP.behaviour(v, 10.5)
        d = v.demand
        assert d.kind[0] == ac.ATT_THRUST and d.throttle[0] == pytest.approx(0.37)
        assert bool(d.boost[0]) == bool(boost) and tuple(d.q_target_ned_frd[0]) == \
            pytest.approx(Q)
    for other_bits in (1, 4, 1 | 2 | 4 | 16):     # without bit 3: the climb-rate reading
        v = Vehicle("GUIDED", {**AP_PARAMS, "GUID_OPTIONS": other_bits},
                    target=_Target(Q, 0.37, 10.0))
        AP.behaviour(v, 10.5)
        assert v.demand.kind[0] == ac.ATT_CLIMB
        assert v.demand.climb_mps[0] == pytest.approx(-(0.5 - 0.37) * 2 * DN)


def test_arducopter_landed_with_a_target_that_does_not_climb_idles():
    for throttle, kind in ((0.5, ac.IDLE), (0.3, ac.IDLE), (0.51, ac.ATT_CLIMB)):
        v = Vehicle("GUIDED", AP_PARAMS, landed=True, target=_Target(Q, throttle, 10.0))
        AP.behaviour(v, 10.5)
        assert v.demand.kind[0] == kind, throttle
    v = Vehicle("GUIDED", {**AP_PARAMS, "GUID_OPTIONS": 8}, landed=True,
                target=_Target(Q, 0.0, 10.0))
    AP.behaviour(v, 10.5)                       # thrust as thrust: the motors get it
    assert v.demand.kind[0] == ac.ATT_THRUST


def test_arducopter_guided_without_a_target_land_and_the_other_modes():
    v = Vehicle("GUIDED", AP_PARAMS)
    AP.behaviour(v, 10.0)
    assert v.calls == [("hold", UP, DN)]
    v = Vehicle("GUIDED", AP_PARAMS, target=_Target(Q, 0.9, 4.0), mode_since_s=5.0)
    AP.behaviour(v, 10.0)                       # only a target from before the mode
    assert v.calls == [("hold", UP, DN)]
    v = Vehicle("GUIDED", AP_PARAMS, target=_Target(Q, 0.9, 5.0), mode_since_s=5.0)
    AP.behaviour(v, 6.0)                        # one from the mode's first instant counts
    assert v.calls == [] and v.demand.kind[0] == ac.ATT_CLIMB
    v = Vehicle("LAND", AP_PARAMS, target=_Target(Q, 0.9, 10.0))
    AP.behaviour(v, 10.0)
    assert v.calls == [("land", pytest.approx(0.6))]
    v = Vehicle("BRAKE", AP_PARAMS)
    AP.behaviour(v, 10.0)
    assert v.calls == [("hold", UP, DN)]
    v = Vehicle("LOITER", AP_PARAMS)            # a pilot mode: the idle RC, descending
    AP.behaviour(v, 10.0)
    assert v.calls == [("position", (3.0, 4.0, -80.0), 2.5, 1.5)]
