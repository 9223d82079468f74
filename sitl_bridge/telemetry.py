"""Telemetry: per-link stream schedules and the per-frame snapshot.

- ``StreamTable``: message id -> interval, as set by SET_MESSAGE_INTERVAL
  (MAV_CMD 511; interval -1 disables, 0 restores the default) or by
  REQUEST_DATA_STREAM (ArduPilot stream groups, used by MAVProxy).
- ``snapshot``: all vehicles' telemetry numbers, vectorised, from the true
  rigid-body state (the emulated EKF is perfect). LOCAL_POSITION_NED is
  relative to each vehicle's own home (its EKF origin) in the home's own
  tangent plane. Swarm ENU -> home ENU is an exact affine map (both are
  affine images of ECEF); :func:`home_frame_affine` fits it once through
  ``frames`` (swarm ENU -> lat/lon/alt -> home ENU) and the snapshot applies
  it to positions and velocities.
"""
from __future__ import annotations

import math

import numpy as np

from swarmctl import frames
from sitl_bridge.flavours import (ATTITUDE, EXTENDED_SYS_STATE, GLOBAL_POSITION_INT,
                                  GPS_GLOBAL_ORIGIN, HEARTBEAT, HOME_POSITION, LOCAL_POSITION_NED,
                                  SYS_STATUS, VFR_HUD, ATTITUDE_QUATERNION, ATTITUDE_TARGET)
from sitl_bridge.packets import TelemetrySnapshot

STREAMABLE = (HEARTBEAT, SYS_STATUS, ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED,
              GLOBAL_POSITION_INT, GPS_GLOBAL_ORIGIN, HOME_POSITION, EXTENDED_SYS_STATE,
              ATTITUDE_TARGET, VFR_HUD)
# ArduPilot's MAV_DATA_STREAM groups (GCS_Common.cpp) restricted to what we stream
DATA_STREAM_GROUPS = {
    2: (SYS_STATUS, EXTENDED_SYS_STATE),          # EXTENDED_STATUS
    6: (GLOBAL_POSITION_INT, LOCAL_POSITION_NED),  # POSITION
    10: (ATTITUDE,),                               # EXTRA1
    11: (VFR_HUD,),                                # EXTRA2
}
DATA_STREAM_GROUPS[0] = tuple(m for g in DATA_STREAM_GROUPS.values() for m in g)  # ALL
MAX_STREAM_HZ = 1000.0
_FLU_TO_FRD = np.array([1.0, -1.0, -1.0])   # body-rate vector FLU -> FRD (frames has only matrices)


class StreamTable:
    """Interval and next due time of each streamed message on one link."""

    def __init__(self, default_hz: dict[int, float], now_s: float):
        self._default_hz = dict(default_hz)
        self.interval_s: dict[int, float] = {m: 1.0 / hz for m, hz in default_hz.items() if hz > 0}
        self._next_s: dict[int, float] = {m: now_s for m in self.interval_s}
        self.interval_s.setdefault(HEARTBEAT, 1.0)
        self._next_s.setdefault(HEARTBEAT, now_s)

    def set_interval(self, msg_id: int, interval_us: float, now_s: float) -> bool:
        """False (DENIED) for messages we cannot stream; HEARTBEAT stays at 1 Hz."""
        if msg_id not in STREAMABLE or msg_id == HEARTBEAT or not math.isfinite(interval_us):
            return False
        if interval_us == 0:
            hz = self._default_hz.get(msg_id, 0.0)
            if hz <= 0:
                self.interval_s.pop(msg_id, None)
                return True
            interval_s = 1.0 / hz
        elif interval_us < 0:
            self.interval_s.pop(msg_id, None)
            return True
        else:
            interval_s = max(interval_us * 1e-6, 1.0 / MAX_STREAM_HZ)
        self.interval_s[msg_id] = interval_s
        self._next_s[msg_id] = now_s
        return True

    def set_group(self, stream_id: int, rate_hz: float, start: bool, now_s: float) -> bool:
        group = DATA_STREAM_GROUPS.get(stream_id)
        if group is None or not math.isfinite(rate_hz):
            return False
        for m in group:
            if start and rate_hz > 0:
                self.set_interval(m, 1e6 / min(rate_hz, MAX_STREAM_HZ), now_s)
            else:
                self.interval_s.pop(m, None)
        return True

    def due(self, now_s: float) -> list[int]:
        out = []
        nxt = self._next_s
        for m, dt in self.interval_s.items():
            t = nxt.get(m, now_s)
            if t <= now_s + 1e-9:
                out.append(m)
                t += dt
                nxt[m] = t if t > now_s else now_s + dt
        return out


def home_frame_affine(home_lla, origin_lla, span_m: float = 1000.0):
    """(A (N,3,3), b (N,3)) with p_home_enu = A p_swarm_enu + b, per vehicle."""
    pts = np.array([[0, 0, 0], [span_m, 0, 0], [0, span_m, 0], [0, 0, span_m]], float)
    lla = frames.enu_to_lla(pts, origin_lla)
    a, b = [], []
    for h in np.asarray(home_lla, float).reshape(-1, 3):
        img = frames.lla_to_enu(lla[:, 0], lla[:, 1], lla[:, 2], tuple(h))
        b.append(img[0])
        a.append(((img[1:] - img[0]) / span_m).T)
    return np.array(a).reshape(-1, 3, 3), np.array(b).reshape(-1, 3)


def snapshot(t_s: float, p_enu_m, v_enu_mps, r_enu_flu, omega_flu_rps, throttle,
             home_lla, home_affine, origin_lla) -> TelemetrySnapshot:
    """Telemetry columns for all N vehicles at vehicle time ``t_s``."""
    lla = frames.enu_to_lla(p_enu_m, origin_lla)                  # (N,3)
    a, b = home_affine
    p_ned = frames.enu_to_ned(np.einsum("nij,nj->ni", a, p_enu_m) + b)
    v_ned = frames.enu_to_ned(np.einsum("nij,nj->ni", a, v_enu_mps))
    r_ned_frd = frames.rot_enu_flu_to_ned_frd(r_enu_flu)
    euler = frames.rot_to_euler_zyx(r_ned_frd)
    q = frames.rot_to_quat(r_ned_frd)
    omega_frd = omega_flu_rps * _FLU_TO_FRD
    hdg = np.mod(np.degrees(euler[:, 2]), 360.0)
    rel_alt = lla[:, 2] - home_lla[:, 2]
    ms = int(t_s * 1000.0)
    return TelemetrySnapshot(
        time_boot_ms=ms, time_usec=int(t_s * 1e6),
        lat_e7=np.round(lla[:, 0] * 1e7).astype(np.int64).tolist(),
        lon_e7=np.round(lla[:, 1] * 1e7).astype(np.int64).tolist(),
        alt_mm=np.round(lla[:, 2] * 1000).astype(np.int64).tolist(),
        rel_alt_mm=np.round(rel_alt * 1000).astype(np.int64).tolist(),
        v_ned_cms=np.clip(np.round(v_ned * 100), -32767, 32767).astype(np.int64).tolist(),
        hdg_cdeg=np.round(hdg * 100).astype(np.int64).clip(0, 35999).tolist(),
        p_local_ned_m=p_ned.tolist(), v_local_ned_mps=v_ned.tolist(),
        euler_ned_frd_rad=euler.tolist(), omega_frd_rps=omega_frd.tolist(), q_ned_frd=q.tolist(),
        groundspeed_mps=np.linalg.norm(v_enu_mps[:, :2], axis=1).tolist(),
        climb_mps=v_enu_mps[:, 2].tolist(), alt_amsl_m=lla[:, 2].tolist(),
        throttle_pct=np.clip(np.round(throttle * 100), 0, 100).astype(np.int64).tolist())
