"""Autopilot flavours: what makes a vehicle look like PX4 or ArduCopter.

Registry ``FLAVOURS``; each flavour owns its HEARTBEAT encoding, custom
modes, parameter table and encoding, AUTOPILOT_VERSION capabilities, default
streams, its rules for SET_ATTITUDE_TARGET and its mode behaviour (the
"autopilot program" that turns mode + targets into a controller demand).
Facts: /work/shared/protocol-notes.md (PX4 offboard, ArduCopter GUIDED).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as _mav

from sitl_bridge import autopilot_control as ac
from sitl_bridge import packets, param_tables
from sitl_bridge.inner_loops import euler_to_quat
from sitl_bridge.params import ParamDef

# MAVLink enums used here (common.xml)
MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_PX4 = 3, 12
MODE_FLAG_CUSTOM, MODE_FLAG_AUTO, MODE_FLAG_GUIDED, MODE_FLAG_STABILIZE = 1, 4, 8, 16
MODE_FLAG_MANUAL_INPUT, MODE_FLAG_ARMED = 64, 128
MAV_STATE_STANDBY, MAV_STATE_ACTIVE, MAV_STATE_CRITICAL = 3, 4, 5
# MAV_PROTOCOL_CAPABILITY bits, from the generated dialect (common.xml)
CAP_SET_ATTITUDE_TARGET = _mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET      # 64
CAP_COMMAND_INT = _mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT                      # 8
CAP_PARAM_ENCODE_BYTEWISE = _mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE  # 16
CAP_MAVLINK2 = _mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2                            # 8192
CAP_PARAM_ENCODE_C_CAST = _mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST      # 131072
MAV_RESULT_ACCEPTED, MAV_RESULT_TEMP_REJECTED, MAV_RESULT_DENIED = 0, 1, 2
MAV_RESULT_UNSUPPORTED, MAV_RESULT_FAILED = 3, 4
TYPE_MASK_RATES, TYPE_MASK_THROTTLE_IGNORE, TYPE_MASK_ATTITUDE_IGNORE = 7, 64, 128

# message ids streamed by the bridge
HEARTBEAT, SYS_STATUS, GPS_GLOBAL_ORIGIN, ATTITUDE, ATTITUDE_QUATERNION = 0, 1, 49, 30, 31
LOCAL_POSITION_NED, GLOBAL_POSITION_INT, VFR_HUD, ATTITUDE_TARGET = 32, 33, 74, 83
HOME_POSITION, EXTENDED_SYS_STATE, AUTOPILOT_VERSION = 242, 245, 148


def lean_limited(q: tuple, lean_max_rad: float) -> tuple:
    """A (w, x, y, z) quaternion whose ZYX roll and pitch are scaled so that
    hypot(roll, pitch) <= ``lean_max_rad`` (ArduCopter's total lean limit)."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    total = math.hypot(roll, pitch)
    if total <= lean_max_rad:
        return q
    return euler_to_quat(roll * lean_max_rad / total, pitch * lean_max_rad / total, yaw)


@dataclass(frozen=True)
class ModeDef:
    name: str
    custom_mode: int
    base_flags: int
    armable: bool = True


def _version(major, minor, patch):
    return (major << 24) | (minor << 16) | (patch << 8) | 255   # FIRMWARE_VERSION_TYPE_OFFICIAL


def takeoff_setpoint(v) -> np.ndarray:
    """Where a take-off climbs to: straight up from where it began (the held x, y) to
    the take-off altitude."""
    return np.array([v.hold_p_enu_m[0], v.hold_p_enu_m[1], v.takeoff_z_enu_m])


class Flavour:
    """Common shape; subclasses fill the tables and the behaviour."""

    name = ""
    mav_autopilot = 0
    param_encoding = ""
    capabilities = 0
    flight_sw_version = 0
    boot_mode = ""
    modes: dict[str, ModeDef] = {}
    default_stream_hz: dict[int, float] = {}
    hover_param = ""
    arm_refused_result = MAV_RESULT_DENIED

    def param_defs(self, sysid: int) -> list[ParamDef]:
        raise NotImplementedError

    def heartbeat_modes(self, mode: str, armed: bool, failsafe: bool) -> tuple[int, int, int]:
        """(base_mode, custom_mode, system_status) of HEARTBEAT."""
        m = self.modes[mode]
        base = MODE_FLAG_CUSTOM | m.base_flags | (MODE_FLAG_ARMED if armed else 0)
        status = MAV_STATE_CRITICAL if failsafe else (MAV_STATE_ACTIVE if armed else MAV_STATE_STANDBY)
        return base, m.custom_mode, status

    def mode_from_custom(self, custom_mode: int) -> str | None:
        for m in self.modes.values():
            if m.custom_mode == custom_mode:
                return m.name
        return None

    def mode_from_do_set_mode(self, p1: float, p2: float, p3: float) -> str | None:
        raise NotImplementedError

    def attitude_target_flown(self, vehicle, q_ned_frd: tuple) -> tuple:
        """The attitude an accepted target is flown at (PX4: as sent)."""
        return q_ned_frd

    def attitude_target_rule(self, vehicle, msg, q_norm: float) -> str | None:
        """Reason the flavour rejects this (already range-checked) target, or None."""
        raise NotImplementedError

    def behaviour(self, v, t_s: float) -> None:
        """Write vehicle ``v``'s demand for this frame (may change its mode)."""
        raise NotImplementedError

    def disarm_delay_s(self, v) -> float:
        raise NotImplementedError

    def offboard_available(self, v) -> bool:
        return False

    def arm_refusal(self, v) -> str | None:
        """STATUSTEXT of a mode-specific arming refusal, or None."""
        return None

    def position_target_rule(self, v) -> str | None:
        """Reason this autopilot does not act on a position target now, or None."""
        return "position targets are not emulated for this autopilot"

    def mission_count(self, mission_type: int) -> int | None:
        """MISSION_COUNT with nothing stored, per MAV_MISSION_TYPE; None: not listed."""
        raise NotImplementedError

    def sys_status_bits(self, v) -> tuple[int, int, int]:
        """SYS_STATUS (present, enabled, health): the emulated sensors, GPS unhealthy
        until the EKF is ready (``ready_after_s``)."""
        present = packets.SENSORS_PRESENT
        health = present if v.ready() else present & ~packets.SENSOR_GPS
        return present, present, health

    # strings (STATUSTEXT) --------------------------------------------------
    not_ready_text = "Arming denied: system not ready"
    mode_not_armable_text = "Arming denied: mode not armable"
    in_air_disarm_text = "Disarming denied: not landed"


class Px4Flavour(Flavour):
    """PX4 v1.14 multicopter, offboard via SET_ATTITUDE_TARGET."""

    name = "px4"
    mav_autopilot = MAV_AUTOPILOT_PX4
    param_encoding = "bytewise"
    capabilities = CAP_MAVLINK2 | CAP_SET_ATTITUDE_TARGET | CAP_PARAM_ENCODE_BYTEWISE | CAP_COMMAND_INT
    flight_sw_version = _version(1, 14, 0)
    boot_mode = "AUTO.LOITER"
    hover_param = "MPC_THR_HOVER"
    _auto = MODE_FLAG_AUTO | MODE_FLAG_GUIDED | MODE_FLAG_STABILIZE
    _manual = MODE_FLAG_MANUAL_INPUT | MODE_FLAG_STABILIZE
    modes = {m.name: m for m in [
        ModeDef("ALTCTL", 2 << 16, _manual),
        ModeDef("POSCTL", 3 << 16, _manual | MODE_FLAG_GUIDED),
        ModeDef("AUTO.TAKEOFF", (4 << 16) | (2 << 24), _auto),
        ModeDef("AUTO.LOITER", (4 << 16) | (3 << 24), _auto),
        ModeDef("AUTO.LAND", (4 << 16) | (6 << 24), _auto, armable=False),
        ModeDef("OFFBOARD", 6 << 16, _auto),
    ]}
    # PX4 "onboard"-like defaults on the offboard link (Hz)
    default_stream_hz = {HEARTBEAT: 1.0, SYS_STATUS: 1.0, EXTENDED_SYS_STATE: 1.0, ATTITUDE: 10.0,
                         ATTITUDE_QUATERNION: 50.0, LOCAL_POSITION_NED: 30.0,
                         GLOBAL_POSITION_INT: 50.0, ATTITUDE_TARGET: 10.0, HOME_POSITION: 0.5,
                         GPS_GLOBAL_ORIGIN: 0.1, VFR_HUD: 4.0}
    failsafe_modes = {0: "POSCTL", 1: "ALTCTL", 3: "AUTO.LOITER", 4: "AUTO.LAND", 5: "AUTO.LOITER"}
    not_ready_text = "Arming denied: Resolve system health failures first"

    def param_defs(self, sysid):
        return param_tables.px4(sysid)

    def mode_from_do_set_mode(self, p1, p2, p3):
        if not int(p1) & MODE_FLAG_CUSTOM:
            return None
        main, sub = int(p2), int(p3)
        if main == 4 and sub == 0:
            sub = 3
        return self.mode_from_custom((main << 16) | ((sub << 24) if main == 4 else 0))

    def attitude_target_rule(self, vehicle, msg, q_norm):
        if msg.type_mask & TYPE_MASK_ATTITUDE_IGNORE:
            return "attitude ignored (rate-only targets unsupported)"
        if msg.type_mask & TYPE_MASK_THROTTLE_IGNORE:
            return "throttle ignored (unsupported)"
        return None

    def disarm_delay_s(self, v):
        return v.params["COM_DISARM_LAND"] if v.has_flown else v.params["COM_DISARM_PRFLT"]

    def offboard_available(self, v) -> bool:
        """PX4 commander OffboardChecks::checkAndReport: offboard is available while
        the last offboard_control_mode (published by the MAVLink receiver for every
        SET_ATTITUDE_TARGET) is younger than COM_OF_LOSS_T. One setpoint suffices:
        the "> 2 Hz for > 1 s" of PX4's user guide is not what the code checks."""
        return v.target is not None and v.setpoint_age_s() < v.params["COM_OF_LOSS_T"]

    @staticmethod
    def land_speed_mps(v) -> float:
        """FlightTaskAuto::_prepareLandSetpoints: math::gradual(dist_to_ground,
        MPC_LAND_ALT2, MPC_LAND_ALT1, MPC_LAND_SPEED, MPC_Z_V_AUTO_DN): the land
        speed below ALT2, the auto descent speed above ALT1, linear between."""
        p = v.params
        h = float(v.p_enu_m[2] - v.home_enu_m[2])
        lo, hi = p["MPC_LAND_ALT2"], max(p["MPC_LAND_ALT1"], p["MPC_LAND_ALT2"])
        slow, fast = p["MPC_LAND_SPEED"], p["MPC_Z_V_AUTO_DN"]
        if h <= lo:
            return slow
        if h >= hi:
            return fast
        return slow + (fast - slow) * (h - lo) / (hi - lo)

    @staticmethod
    def takeoff_acceptance_m(v) -> float:
        """MissionBlock::is_mission_item_reached_or_completed for a multicopter's
        take-off: reached once the altitude is above the take-off altitude less
        NAV_MC_ALT_RAD (the navigator's altitude acceptance), or less half the
        take-off height when that is below NAV_MC_ALT_RAD."""
        rad = float(v.params["NAV_MC_ALT_RAD"])
        height = float(v.takeoff_z_enu_m - v.home_enu_m[2])
        return height / 2.0 if 0.0 < height < rad else rad

    def mission_count(self, mission_type):
        """mavlink_mission.cpp handle_mission_request_list: the stored count of the
        type (0 here); any other type answers 0 too (current_item_count's default)."""
        return 0

    def arm_refusal(self, v):
        """OFFBOARD's mode requirement (the offboard signal) holds for arming too."""
        if v.mode == "OFFBOARD" and not self.offboard_available(v):
            return "Arming denied: offboard signal lost"
        return None

    def sys_status_bits(self, v):
        """PX4 SYS_STATUS.hpp: health bit of every component without a failure;
        MAV_SYS_STATUS_PREARM_CHECK healthy when arming is possible in the current
        mode (MAVSDK's ``health.is_armable``). PX4 reports no GEOFENCE bit at all."""
        present, enabled, health = super().sys_status_bits(v)
        if v.ready() and self.modes[v.mode].armable and self.arm_refusal(v) is None:
            health |= packets.SENSOR_PREARM_CHECK
        return present, enabled, health

    def behaviour(self, v, t_s):
        d, i = v.demand, v.index
        if not v.armed:
            d.kind[i] = ac.IDLE
            return
        if v.mode == "OFFBOARD":
            if not self.offboard_available(v):
                new = self.failsafe_modes.get(int(v.params["COM_OBL_RC_ACT"]), "AUTO.LOITER")
                v.failsafe(new, "Failsafe activated: offboard signal lost, " + new)
            else:
                tgt = v.target
                d.kind[i] = ac.ATT_THRUST
                d.q_target_ned_frd[i] = tgt.q_ned_frd
                d.throttle[i] = tgt.throttle
                d.boost[i] = False
                return
        if v.mode == "AUTO.TAKEOFF":
            if v.p_enu_m[2] > v.takeoff_z_enu_m - self.takeoff_acceptance_m(v):
                # the loiter item is the take-off's setpoint (setLoiterItemFromCurrent-
                # PositionSetpoint): the climb goes on to the take-off height in LOITER
                setpoint = takeoff_setpoint(v)
                v.set_mode("AUTO.LOITER", t_s)
                v.hold_p_enu_m = setpoint
            else:
                v.demand_position(takeoff_setpoint(v), v.params["MPC_TKO_SPEED"],
                                  v.params["MPC_Z_VEL_MAX_DN"])
                return
        if v.mode == "AUTO.LAND":
            v.demand_land(self.land_speed_mps(v))
            return
        v.demand_hold(v.params["MPC_Z_VEL_MAX_UP"], v.params["MPC_Z_VEL_MAX_DN"])


class ArduPilotFlavour(Flavour):
    """ArduCopter 4.5, GUIDED / GUIDED_NOGPS attitude targets."""

    name = "ardupilot"
    mav_autopilot = MAV_AUTOPILOT_ARDUPILOTMEGA
    param_encoding = "c_cast"
    capabilities = (CAP_MAVLINK2 | CAP_SET_ATTITUDE_TARGET | CAP_PARAM_ENCODE_C_CAST
                    | CAP_COMMAND_INT)
    flight_sw_version = _version(4, 5, 0)
    boot_mode = "STABILIZE"
    hover_param = "MOT_THST_HOVER"
    arm_refused_result = MAV_RESULT_FAILED
    _st = MODE_FLAG_STABILIZE
    modes = {m.name: m for m in [
        ModeDef("STABILIZE", 0, _st | MODE_FLAG_MANUAL_INPUT),
        ModeDef("ALT_HOLD", 2, _st | MODE_FLAG_MANUAL_INPUT),
        ModeDef("GUIDED", 4, _st | MODE_FLAG_GUIDED),
        ModeDef("LOITER", 5, _st | MODE_FLAG_MANUAL_INPUT),
        ModeDef("LAND", 9, _st | MODE_FLAG_AUTO, armable=False),
        ModeDef("BRAKE", 17, _st, armable=False),
        ModeDef("GUIDED_NOGPS", 20, _st | MODE_FLAG_GUIDED),
    ]}
    default_stream_hz = {HEARTBEAT: 1.0}   # nothing else until asked (ArduPilot SITL)
    not_ready_text = "PreArm: Need Position Estimate"
    mode_not_armable_text = "Arm: Mode not armable"
    in_air_disarm_text = "Arm: Disarm refused, not landed"

    def param_defs(self, sysid):
        return param_tables.ardupilot(sysid)

    def mode_from_do_set_mode(self, p1, p2, p3):
        if not int(p1) & MODE_FLAG_CUSTOM:
            return None
        return self.mode_from_custom(int(p2))

    def attitude_target_flown(self, vehicle, q_ned_frd):
        """ModeGuided::angle_control_run: roll and pitch scaled down together so that
        their total lean is at most ANGLE_MAX (centidegrees), yaw kept."""
        return lean_limited(q_ned_frd, math.radians(float(vehicle.params["ANGLE_MAX"]) / 100.0))

    def attitude_target_rule(self, vehicle, msg, q_norm):
        """GCS_MAVLINK_Copter::handle_message_set_attitude_target (ArduCopter 4.x)."""
        if vehicle.mode not in ("GUIDED", "GUIDED_NOGPS"):
            return f"not in GUIDED (mode {vehicle.mode})"
        if msg.type_mask & TYPE_MASK_THROTTLE_IGNORE:
            return "THROTTLE_IGNORE set"
        rates = msg.type_mask & TYPE_MASK_RATES
        if rates not in (0, TYPE_MASK_RATES):
            return "partial body-rate mask"
        if msg.type_mask & TYPE_MASK_ATTITUDE_IGNORE:
            return "attitude ignored (rate-only targets unsupported)"
        if abs(1.0 - q_norm * q_norm) >= 1e-3:    # AP_Math QuaternionT::is_unit_length
            return "non-unit quaternion"
        return None

    def disarm_delay_s(self, v):
        return 1.0 if v.mode == "LAND" else float(v.params["DISARM_DELAY"])

    def mission_count(self, mission_type):
        """MissionItemProtocol: the mission always holds home as item 0; fence and
        rally empty; other types (e.g. ALL) have no protocol: MISSION_ACK UNSUPPORTED."""
        return {0: 1, 1: 0, 2: 0}.get(mission_type)

    def position_target_rule(self, v):
        """GCS_MAVLINK_Copter: position targets act only in GUIDED (GUIDED_NOGPS has no
        position to fly to)."""
        if v.mode != "GUIDED":
            return f"not in GUIDED (mode {v.mode})"
        return None

    def sys_status_bits(self, v):
        """GCS_MAVLINK::update_sensor_status_flags: GEOFENCE healthy unless the fence
        failed (no fence: neither present nor enabled, but healthy; MAVProxy reads a
        cleared health bit as "fence breach"); PREARM_CHECK present, enabled with
        ARMING_CHECK, healthy when the pre-arm checks pass."""
        present, enabled, health = super().sys_status_bits(v)
        pre = packets.SENSOR_PREARM_CHECK
        present |= pre
        enabled |= pre if int(v.params["ARMING_CHECK"]) else 0
        health |= packets.SENSOR_GEOFENCE | (pre if v.ready() else 0)
        return present, enabled, health

    @staticmethod
    def climb_rate_mps(throttle, p) -> float:
        """Thrust field as climb rate: 0.5 holds, WPNAV_SPEED_UP/DN (cm/s) at the ends."""
        if throttle >= 0.5:
            return (throttle - 0.5) * 2.0 * p["WPNAV_SPEED_UP"] / 100.0
        return -(0.5 - throttle) * 2.0 * p["WPNAV_SPEED_DN"] / 100.0

    def behaviour(self, v, t_s):
        d, i, p = v.demand, v.index, v.params
        if not v.armed:
            d.kind[i] = ac.IDLE
            return
        up, dn = p["WPNAV_SPEED_UP"] / 100.0, p["WPNAV_SPEED_DN"] / 100.0
        if v.mode in ("GUIDED", "GUIDED_NOGPS"):
            if v.takeoff_z_enu_m is not None:
                if abs(v.p_enu_m[2] - v.takeoff_z_enu_m) < 0.15:
                    # _AutoTakeoff's completion position (what GUIDED then holds
                    # without a target)
                    v.hold_p_enu_m = takeoff_setpoint(v)
                    v.takeoff_z_enu_m = None
                else:
                    v.demand_position(takeoff_setpoint(v), up, dn)
                    return
            tgt, pt = v.target, v.position_target
            att = tgt is not None and tgt.t_rx_s >= v.mode_since_s
            if pt is not None and (not att or pt.t_rx_s >= tgt.t_rx_s):
                self._fly_to(v, pt, up, dn)       # set_destination: held, no timeout
                return
            if att:
                if t_s - tgt.t_rx_s > p["GUID_TIMEOUT"]:
                    if not v.guided_timed_out:
                        v.guided_timed_out = True
                        v.statustext(4, "Guided: attitude target timeout, levelling")
                    d.kind[i] = ac.ATT_CLIMB
                    d.q_target_ned_frd[i] = tgt.q_ned_frd
                    d.level[i] = True
                    d.climb_mps[i] = 0.0
                elif int(p["GUID_OPTIONS"]) & 8:
                    d.kind[i] = ac.ATT_THRUST
                    d.q_target_ned_frd[i] = tgt.q_ned_frd
                    d.throttle[i] = tgt.throttle
                    d.boost[i] = int(p["ATC_ANGLE_BOOST"]) != 0
                else:
                    d.kind[i] = ac.ATT_CLIMB
                    d.q_target_ned_frd[i] = tgt.q_ned_frd
                    d.climb_mps[i] = self.climb_rate_mps(tgt.throttle, p)
                if v.landed and d.kind[i] == ac.ATT_CLIMB and d.climb_mps[i] <= 0.0:
                    d.kind[i] = ac.IDLE
                return
        if v.mode == "LAND":
            v.demand_land(p["LAND_SPEED"] / 100.0)
            return
        if v.mode in self.pilot_modes:
            self._pilot_without_rc(v)
            return
        v.demand_hold(up, dn)

    @staticmethod
    def _fly_to(v, pt, up_mps, dn_mps) -> None:
        if v.landed:     # GUIDED does not take off on a position target (NAV_TAKEOFF does)
            v.demand.kind[v.index] = ac.IDLE
            return
        v.demand_position(pt.p_enu_m, up_mps, dn_mps)
        if pt.yaw_enu_rad is not None:
            v.demand.yaw_target_enu_rad[v.index] = pt.yaw_enu_rad

    #: modes flown from the RC sticks (ArduCopter mode.h: has_manual_throttle or
    #: get_pilot_desired_climb_rate)
    pilot_modes = ("STABILIZE", "ALT_HOLD", "LOITER")
    #: ArduPilot SITL's RC input when nobody flies it: sticks centred, throttle at
    #: its minimum (RC3 1000 us, control_in 0)
    rc_throttle_control = 0.0

    def pilot_climb_rate_mps(self, p) -> float:
        """Copter::get_pilot_desired_climb_rate(throttle_control) with THR_DZ 100 and
        mid stick 500: below the dead band -PILOT_SPEED_DN (0: PILOT_SPEED_UP) at
        the bottom, linearly to 0 at the band."""
        thr, mid, dz = self.rc_throttle_control, 500.0, 100.0
        speed_dn = p["PILOT_SPEED_DN"] or p["PILOT_SPEED_UP"]
        if thr < mid - dz:
            return speed_dn * (thr - (mid - dz)) / (mid - dz) / 100.0
        if thr > mid + dz:
            return p["PILOT_SPEED_UP"] * (thr - (mid + dz)) / (1000.0 - (mid + dz)) / 100.0
        return 0.0

    def _pilot_without_rc(self, v) -> None:
        """The pilot modes with SITL's idle RC (throttle low, sticks centred).

        LOITER holds x/y and descends at the stick's climb rate (mode_loiter.cpp:
        target_climb_rate = get_pilot_desired_climb_rate(throttle)); ALT_HOLD
        levels and descends the same way without holding x/y; STABILIZE passes the
        throttle stick to the motors (manual throttle): zero, the vehicle falls.
        Landed, the motors idle and DISARM_DELAY disarms."""
        d, i, p = v.demand, v.index, v.params
        if v.landed:
            d.kind[i] = ac.IDLE
            return
        climb = self.pilot_climb_rate_mps(p)
        up = p["PILOT_SPEED_UP"] / 100.0
        if v.mode == "LOITER":
            hp = v.hold_p_enu_m     # a target far away in the stick's direction, rate-limited
            z = hp[2] if climb == 0.0 else v.p_enu_m[2] + math.copysign(100.0, climb)
            v.demand_position((hp[0], hp[1], z), climb if climb > 0 else up,
                              -climb if climb < 0 else up)
            return
        psi = math.pi / 2 - v.hold_yaw_enu_rad          # heading, NED yaw
        d.q_target_ned_frd[i] = (math.cos(psi / 2), 0.0, 0.0, math.sin(psi / 2))
        d.level[i] = True
        if v.mode == "ALT_HOLD":
            d.kind[i] = ac.ATT_CLIMB
            d.climb_mps[i] = climb
        else:
            d.kind[i] = ac.ATT_THRUST
            d.throttle[i] = self.rc_throttle_control / 1000.0


FLAVOURS: dict[str, Flavour] = {f.name: f for f in (Px4Flavour(), ArduPilotFlavour())}


def get_flavour(name: str) -> Flavour:
    try:
        return FLAVOURS[name]
    except KeyError:
        raise ValueError(f"unknown autopilot flavour {name!r}; known: {sorted(FLAVOURS)}") from None
