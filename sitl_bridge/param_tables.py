"""Parameter tables of the two flavours (names, MAVLink types, defaults, ranges).

Only data: ``flavours`` hands them to each vehicle's ``params.ParamStore``.
"""
from __future__ import annotations

from sitl_bridge.params import (MAV_PARAM_TYPE_INT8, MAV_PARAM_TYPE_INT16, MAV_PARAM_TYPE_INT32,
                                ParamDef)

MAV_TYPE_QUADROTOR = 2   # MAV_TYPE (common.xml)


def px4(sysid: int) -> list[ParamDef]:
    """The parameters the emulation uses, plus those a ground station's setup
    pages read on connect (airframe, sensor calibration ids, RC mapping, flight
    modes, battery, failsafe actions, return, geofence), with PX4 v1.14's names,
    types (integers INT32) and defaults; the latter are stored and settable
    but change nothing in the emulation. Sorted by name, as PX4 lists them."""
    i32 = MAV_PARAM_TYPE_INT32
    defs = [
        ParamDef("BAT1_N_CELLS", 3, i32, 1, 16),
        ParamDef("BAT1_V_CHARGED", 4.05, min_value=3.0, max_value=5.0),
        ParamDef("BAT1_V_EMPTY", 3.6, min_value=2.5, max_value=4.5),
        # non-zero device ids = calibrated sensors (ids of PX4 SIH's simulated sensors)
        ParamDef("CAL_ACC0_ID", 1310988, i32, 0, 2**31 - 1),
        ParamDef("CAL_GYRO0_ID", 1310988, i32, 0, 2**31 - 1),
        ParamDef("CAL_MAG0_ID", 197388, i32, 0, 2**31 - 1),
        ParamDef("COM_DISARM_LAND", 2.0, min_value=-1.0, max_value=20.0),
        ParamDef("COM_DISARM_PRFLT", 10.0, min_value=-1.0, max_value=30.0),
        ParamDef("COM_DL_LOSS_T", 10, i32, 5, 300),
        *[ParamDef(f"COM_FLTMODE{k}", -1, i32, -1, 20) for k in range(1, 7)],
        ParamDef("COM_LOW_BAT_ACT", 0, i32, 0, 3),
        ParamDef("COM_OBL_RC_ACT", 0, i32, 0, 7),
        ParamDef("COM_OF_LOSS_T", 1.0, min_value=0.0, max_value=60.0),
        ParamDef("COM_RC_IN_MODE", 3, i32, 0, 4),
        ParamDef("COM_RC_LOSS_T", 0.5, min_value=0.0, max_value=35.0),
        ParamDef("GF_ACTION", 2, i32, 0, 5),
        ParamDef("GF_MAX_HOR_DIST", 0.0, min_value=0.0, max_value=10000.0),
        ParamDef("GF_MAX_VER_DIST", 0.0, min_value=0.0, max_value=10000.0),
        ParamDef("MAV_COMP_ID", 1, i32, 1, 250),
        ParamDef("MAV_SYS_ID", sysid, i32, 1, 250),
        ParamDef("MAV_TYPE", MAV_TYPE_QUADROTOR, i32, 0, 40),
        ParamDef("MIS_TAKEOFF_ALT", 2.5, min_value=0.0, max_value=100.0),
        ParamDef("MC_PITCH_P", 6.5, min_value=0.0, max_value=12.0),
        ParamDef("MC_ROLL_P", 6.5, min_value=0.0, max_value=12.0),
        ParamDef("MPC_LAND_ALT1", 10.0, min_value=0.0, max_value=122.0),
        ParamDef("MPC_LAND_ALT2", 5.0, min_value=0.0, max_value=122.0),
        ParamDef("MPC_LAND_SPEED", 0.7, min_value=0.2, max_value=3.0),
        ParamDef("MPC_THR_HOVER", 0.5, min_value=0.1, max_value=0.8),
        ParamDef("MPC_TKO_SPEED", 1.5, min_value=1.0, max_value=5.0),
        ParamDef("MPC_XY_CRUISE", 5.0, min_value=3.0, max_value=20.0),
        ParamDef("MPC_XY_VEL_MAX", 12.0, min_value=0.0, max_value=20.0),
        ParamDef("MPC_Z_VEL_MAX_DN", 1.5, min_value=0.5, max_value=4.0),
        ParamDef("MPC_Z_VEL_MAX_UP", 3.0, min_value=0.5, max_value=8.0),
        ParamDef("MPC_Z_V_AUTO_DN", 1.5, min_value=0.5, max_value=4.0),
        ParamDef("NAV_ACC_RAD", 10.0, min_value=0.05, max_value=200.0),
        ParamDef("NAV_DLL_ACT", 0, i32, 0, 6),
        ParamDef("NAV_MC_ALT_RAD", 0.8, min_value=0.05, max_value=200.0),
        ParamDef("NAV_RCL_ACT", 2, i32, 0, 6),
        *[ParamDef(f"RC_MAP_{ch}", 0, i32, 0, 18)
          for ch in ("FLTMODE", "PITCH", "ROLL", "THROTTLE", "YAW")],
        ParamDef("RTL_DESCEND_ALT", 30.0, min_value=2.0, max_value=500.0),
        ParamDef("RTL_LAND_DELAY", 0.0, min_value=-1.0, max_value=300.0),
        ParamDef("RTL_RETURN_ALT", 60.0, min_value=0.0, max_value=150.0),
        ParamDef("SYS_AUTOCONFIG", 0, i32, 0, 2),
        ParamDef("SYS_AUTOSTART", 10040, i32, 0, 9999999),
        ParamDef("SYS_HITL", 0, i32, -1, 2),
    ]
    return sorted(defs, key=lambda d: d.name)


def ardupilot(sysid: int) -> list[ParamDef]:
    """ArduCopter 4.5 parameters the emulation uses, and the fence's an agent reads
    (integers typed as ArduPilot declares them: AP_Int8/16/32)."""
    i8, i16, i32 = MAV_PARAM_TYPE_INT8, MAV_PARAM_TYPE_INT16, MAV_PARAM_TYPE_INT32
    return [
        ParamDef("ANGLE_MAX", 3000, i16, 1000, 8000),
        ParamDef("ARMING_CHECK", 1, i32, 0, 1 << 20),
        ParamDef("ATC_ANGLE_BOOST", 1, i8, 0, 1),
        ParamDef("ATC_INPUT_TC", 0.15, min_value=0.0, max_value=1.0),
        ParamDef("DISARM_DELAY", 10, i8, 0, 127),
        # AC_Fence (stored, not enforced): FENCE_TYPE bits 1 max altitude, 2 circle, 4 polygon
        ParamDef("FENCE_ALT_MAX", 100.0, min_value=10.0, max_value=1000.0),
        ParamDef("FENCE_AUTOENABLE", 0, i8, 0, 3),
        ParamDef("FENCE_ENABLE", 0, i8, 0, 1),
        ParamDef("FENCE_TYPE", 7, i8, 0, 15),
        ParamDef("FRAME_CLASS", 1, i8, 0, 20),
        ParamDef("FRAME_TYPE", 1, i8, 0, 20),
        ParamDef("GUID_OPTIONS", 0, i32, 0, 1 << 12),
        ParamDef("GUID_TIMEOUT", 3.0, min_value=0.1, max_value=5.0),
        ParamDef("LAND_SPEED", 50, i16, 30, 200),
        ParamDef("MAV_SYSID", sysid, i16, 1, 255),
        ParamDef("MOT_HOVER_LEARN", 0, i8, 0, 2),
        ParamDef("MOT_THST_HOVER", 0.39, min_value=0.125, max_value=0.6875),
        ParamDef("PILOT_SPEED_DN", 0, i16, 0, 500),
        ParamDef("PILOT_SPEED_UP", 250, i16, 50, 500),
        ParamDef("SYSID_MYGCS", 255, i16, 1, 255),
        ParamDef("WPNAV_SPEED_DN", 150.0, min_value=10.0, max_value=500.0),
        ParamDef("WPNAV_SPEED_UP", 250.0, min_value=10.0, max_value=1000.0),
    ]
