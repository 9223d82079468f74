"""The bridge's per-frame numba kernels against straightforward numpy references.

``scalar_frames`` against ``swarmctl.frames``; ``telemetry.snapshot`` and
``autopilot_control.autopilot_commands`` against the vectorised numpy forms
they replaced (kept here, ``_ref_*``, as the readable specification).
"""
import numpy as np
import pytest

from sitl_bridge import autopilot_control as ac
from sitl_bridge import packets as pk
from sitl_bridge import telemetry
from sitl_bridge.spec import DEFAULT_ORIGIN_LLA
from swarmctl import frames

G = ac.G_MPS2
TOL = dict(rtol=1e-12, atol=1e-12)


# --- numpy references (the implementations the kernels replaced) -------------------------
def _ref_angle_boost(throttle, cos_tilt, cos_tilt_target):
    """ArduCopter's boosted throttle, capped at 1 (the motors' limit)."""
    inverted = np.clip(10.0 * cos_tilt, 0.0, 1.0)
    return np.minimum(throttle * inverted / np.clip(cos_tilt_target, 0.1, 1.0), 1.0)


def _ref_attitude_from_thrust_axis(b3_enu, yaw_enu_rad):
    """ZYX ENU/FLU Euler angles whose body z is ``b3_enu`` and heading ``yaw``."""
    b1c = np.stack([np.cos(yaw_enu_rad), np.sin(yaw_enu_rad), np.zeros_like(yaw_enu_rad)], -1)
    b2 = np.cross(b3_enu, b1c)
    b2 /= np.maximum(np.linalg.norm(b2, axis=-1, keepdims=True), 1e-9)
    b1 = np.cross(b2, b3_enu)
    r = np.stack([b1, b2, b3_enu], axis=-1)
    return frames.rot_to_euler_zyx(r)


def _ref_autopilot_commands(d: ac.DemandArrays, p_enu_m, v_enu_mps, r_enu_flu, mass_kg,
                            drag_nspm, n_per_throttle, thrust_max_n, gains=ac.HoldGains()):
    """Thrust command (N,) in N and attitude setpoint (N,3) for every vehicle."""
    n = d.kind.shape[0]
    euler_now = frames.rot_to_euler_zyx(r_enu_flu)
    cos_tilt = r_enu_flu[:, 2, 2]
    weight_n = mass_kg * G
    thrust = np.zeros(n)
    euler = euler_now.copy()
    euler[:, :2] = 0.0   # idle: level at the current heading

    att = (d.kind == ac.ATT_THRUST) | (d.kind == ac.ATT_CLIMB)
    if np.any(att):
        e = frames.rot_to_euler_zyx(frames.rot_enu_flu_from_quat_ned_frd(d.q_target_ned_frd[att]))
        e[d.level[att], :2] = 0.0
        euler[att] = e

    k = d.kind == ac.ATT_THRUST
    if np.any(k):
        cos_tilt_target = np.cos(euler[k, 0]) * np.cos(euler[k, 1])   # R[2,2] of ZYX angles
        thr = np.where(d.boost[k], _ref_angle_boost(d.throttle[k], cos_tilt[k], cos_tilt_target),
                       d.throttle[k])
        thrust[k] = thr * n_per_throttle[k]

    k = d.kind == ac.ATT_CLIMB
    if np.any(k):
        a_z = gains.climb_p_per_s * (d.climb_mps[k] - v_enu_mps[k, 2])
        f_z = mass_kg[k] * (G + np.clip(a_z, -0.7 * G, G)) \
            + drag_nspm[k, 2] * v_enu_mps[k, 2]
        thrust[k] = f_z / np.clip(cos_tilt[k], 0.5, 1.0)

    k = d.kind == ac.POSITION
    if np.any(k):
        e = d.p_target_enu_m[k] - p_enu_m[k]
        v_des = gains.pos_p_per_s * e
        vxy = np.linalg.norm(v_des[:, :2], axis=1, keepdims=True)
        v_des[:, :2] *= np.minimum(1.0, gains.vel_xy_max_mps / np.maximum(vxy, 1e-9))
        v_des[:, 2] = np.clip(v_des[:, 2], -d.v_dn_max_mps[k], d.v_up_max_mps[k])
        a = gains.vel_p_per_s * (v_des - v_enu_mps[k])
        a_xy_max = G * np.tan(gains.tilt_max_rad)
        axy = np.linalg.norm(a[:, :2], axis=1, keepdims=True)
        a[:, :2] *= np.minimum(1.0, a_xy_max / np.maximum(axy, 1e-9))
        a[:, 2] = np.clip(a[:, 2], -0.7 * G, G)
        f = mass_kg[k, None] * (a + np.array([0.0, 0.0, G])) + drag_nspm[k] * v_enu_mps[k]
        f_norm = np.linalg.norm(f, axis=1)
        b3 = f / np.maximum(f_norm, 1e-9)[:, None]
        euler[k] = _ref_attitude_from_thrust_axis(b3, d.yaw_target_enu_rad[k])
        thrust[k] = f_norm

    thrust = np.clip(thrust, 0.0, thrust_max_n)
    return thrust, euler, weight_n


def _ref_snapshot(t_s: float, p_enu_m, v_enu_mps, r_enu_flu, omega_flu_rps, throttle,
                  home_lla, home_affine, origin_lla) -> dict:
    """Telemetry columns for all N vehicles at vehicle time ``t_s`` (TelemetrySnapshot fields)."""
    lla = frames.enu_to_lla(p_enu_m, origin_lla)                  # (N,3)
    a, b = home_affine
    p_ned = frames.enu_to_ned(np.einsum("nij,nj->ni", a, p_enu_m) + b)
    v_ned = frames.enu_to_ned(np.einsum("nij,nj->ni", a, v_enu_mps))
    r_ned_frd = frames.rot_enu_flu_to_ned_frd(r_enu_flu)
    euler = frames.rot_to_euler_zyx(r_ned_frd)
    q = frames.rot_to_quat(r_ned_frd)
    omega_frd = omega_flu_rps * np.array([1.0, -1.0, -1.0])
    hdg = np.mod(np.degrees(euler[:, 2]), 360.0)
    rel_alt = lla[:, 2] - home_lla[:, 2]
    ms = int(t_s * 1000.0)
    return dict(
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


def _random_quats(rng, n):
    """Random non-unit quaternions (either sign of w), plus each Shepperd branch's case."""
    q = rng.normal(size=(n, 4)) * rng.uniform(0.5, 2.0, (n, 1))
    special = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1],
                        [0.01, 1, 0.02, -0.03], [0.01, 0.02, 1, -0.03], [-0.01, 0.02, 0.03, 1],
                        [-1, 0, 0, 1e-3]], float)
    return np.concatenate([q, special])


# --- kernels vs the references ---------------------------------------------------------------
def test_snapshot_kernel_matches_numpy_reference():
    rng = np.random.default_rng(3)
    n = 300
    origin = DEFAULT_ORIGIN_LLA
    p = rng.uniform(-3000, 3000, (n, 3))
    v = rng.normal(0, 10, (n, 3))
    v[:5] = [[400, -400, 1], [-400, 0, 400], [0, 0, -400], [1e-9, 0, 0], [0, 0, 0]]   # int16 clip
    q = _random_quats(rng, n - 8)
    w = rng.normal(0, 2, (n, 3))
    throttle = rng.uniform(-0.2, 1.3, n)
    home_enu = rng.uniform(-500, 500, (n, 3))
    home_lla = frames.enu_to_lla(home_enu, origin)
    affine = telemetry.home_frame_affine(home_lla, origin)
    t = 12.345678
    got = telemetry.snapshot(t, p, v, q, w, throttle, home_lla, affine, origin)
    ref = _ref_snapshot(t, p, v, frames.quat_to_rot(q), w, throttle, home_lla, affine, origin)
    assert (got.time_boot_ms, got.time_usec) == (ref["time_boot_ms"], ref["time_usec"])
    f, k = np.array(got.floats), np.array(got.ints)
    assert k.dtype == np.int64 and f.shape == (n, pk.N_FLOAT_COLS)
    ints = {"lat_e7": pk.I_LAT, "lon_e7": pk.I_LON, "alt_mm": pk.I_ALT,
            "rel_alt_mm": pk.I_REL_ALT, "v_ned_cms": pk.I_V_NED, "hdg_cdeg": pk.I_HDG,
            "throttle_pct": pk.I_THROTTLE}
    floats = {"p_local_ned_m": pk.F_P_NED, "v_local_ned_mps": pk.F_V_NED,
              "euler_ned_frd_rad": pk.F_EULER, "omega_frd_rps": pk.F_OMEGA, "q_ned_frd": pk.F_Q,
              "groundspeed_mps": pk.F_GROUNDSPEED, "climb_mps": pk.F_CLIMB,
              "alt_amsl_m": pk.F_ALT_AMSL}
    assert len(ints) + len(floats) + 2 == len(ref)
    for name, col in ints.items():
        assert k[:, col].tolist() == ref[name], name
    for name, col in floats.items():
        np.testing.assert_allclose(f[:, col], ref[name], rtol=1e-12, atol=1e-9, err_msg=name)
    assert k[:, pk.I_HDG].min() >= 0 and k[:, pk.I_HDG].max() <= 35999


def _random_demands(rng, n):
    d = ac.DemandArrays.zeros(n)
    d.kind[:] = rng.integers(0, 4, n)
    d.q_target_ned_frd[:] = _random_quats(rng, n - 8)
    d.level[:] = rng.random(n) < 0.3
    d.throttle[:] = rng.uniform(0, 1, n)
    d.boost[:] = rng.random(n) < 0.5
    d.climb_mps[:] = rng.uniform(-3, 3, n)
    d.p_target_enu_m[:] = rng.uniform(-50, 50, (n, 3))
    d.p_target_enu_m[:4] = 0.0                       # at the target: zero speed demand
    d.v_up_max_mps[:] = rng.uniform(0.5, 3, n)
    d.v_dn_max_mps[:] = rng.uniform(0.5, 3, n)
    d.yaw_target_enu_rad[:] = rng.uniform(-4, 4, n)
    return d


@pytest.mark.parametrize("bounded", [True, False])
def test_autopilot_commands_kernel_matches_numpy_reference(bounded):
    rng = np.random.default_rng(4)
    n = 400
    d = _random_demands(rng, n)
    p = rng.uniform(-50, 50, (n, 3))
    p[:4] = 0.0
    v = rng.normal(0, 3, (n, 3))
    v[:4] = 0.0
    r = frames.quat_to_rot(_random_quats(rng, n - 8))   # includes upside-down tilts
    mass = rng.uniform(0.5, 3, n)
    drag = rng.uniform(0, 0.5, (n, 3))
    npt = mass * G / rng.uniform(0.3, 0.6, n)
    tmax = npt * rng.uniform(0.5, 1.0, n) if bounded else None
    gains = ac.HoldGains(pos_p_per_s=1.3, vel_p_per_s=2.5, climb_p_per_s=3.0, vel_xy_max_mps=4.0,
                         tilt_max_rad=0.5)
    for g in (ac.HoldGains(), gains):
        thrust, euler, weight = ac.autopilot_commands(d, p, v, r, mass, drag, npt, tmax, g)
        t_ref, e_ref, w_ref = _ref_autopilot_commands(d, p, v, r, mass, drag, npt, tmax, g)
        np.testing.assert_allclose(thrust, t_ref, **TOL)
        np.testing.assert_allclose(euler, e_ref, **TOL)
        np.testing.assert_array_equal(weight, w_ref)
    assert set(np.unique(d.kind)) == {ac.IDLE, ac.ATT_THRUST, ac.ATT_CLIMB, ac.POSITION}
