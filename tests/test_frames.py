"""Frame conversions: one module, checked against physical meaning."""
import numpy as np
import pytest

from swarmctl import frames


def test_enu_ned_roundtrip_and_meaning():
    v = np.array([1.0, 2.0, 3.0])  # east 1, north 2, up 3
    assert np.allclose(frames.enu_to_ned(v), [2.0, 1.0, -3.0])
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 3))
    assert np.allclose(frames.ned_to_enu(frames.enu_to_ned(x)), x)


def test_quat_rot_roundtrip_random():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.sign(q[:, :1])
    r = frames.quat_to_rot(q)
    assert np.allclose(np.einsum("nij,nkj->nik", r, r), np.eye(3), atol=1e-12)
    assert np.allclose(frames.rot_to_quat(r), q, atol=1e-12)


def test_euler_roundtrip():
    rng = np.random.default_rng(2)
    e = rng.uniform([-1.5, -1.5, -3.1], [1.5, 1.5, 3.1], size=(100, 3))
    assert np.allclose(frames.rot_to_euler_zyx(frames.euler_zyx_to_rot(e)), e)


def test_level_east_facing_enu_is_yaw_90_in_ned():
    # FLU body facing east, level: ENU yaw 0. In NED that heading is yaw +90 deg.
    q = frames.quat_ned_frd_from_rot_enu_flu(np.eye(3))
    e_ned = frames.rot_to_euler_zyx(frames.quat_to_rot(q))
    assert np.allclose(e_ned, [0.0, 0.0, np.pi / 2])


def test_tilt_toward_north_is_negative_ned_pitch():
    # Thrust axis tilted 10 deg toward north with nose north (ENU yaw 90 deg):
    # a MAVLink vehicle pitches nose-down: pitch = -10 deg, and body z (down)
    # in NED is (-sin10, 0, -cos10)*(-1) ... i.e. thrust (up-axis) points north.
    tilt = np.radians(10)
    r_enu = frames.euler_zyx_to_rot(np.array([0.0, 0.0, np.pi / 2])) @ \
        frames.euler_zyx_to_rot(np.array([0.0, tilt, 0.0]))
    thrust_axis_enu = r_enu[:, 2]
    assert thrust_axis_enu[1] > 0.17  # points north
    e_ned = frames.rot_to_euler_zyx(frames.rot_enu_flu_to_ned_frd(r_enu))
    assert np.allclose(e_ned, [0.0, -tilt, 0.0], atol=1e-12)


def test_geodetic_roundtrip_and_scale():
    origin = (47.397742, 8.545594, 488.0)
    p = np.array([[100.0, -50.0, 20.0], [0.0, 0.0, 0.0], [-3000.0, 2500.0, -10.0]])
    lla = frames.enu_to_lla(p, origin)
    back = frames.lla_to_enu(lla[:, 0], lla[:, 1], lla[:, 2], origin)
    assert np.allclose(back, p, atol=1e-6)
    # one arc-second of latitude is about 30.9 m
    d = frames.lla_to_enu(origin[0] + 1 / 3600, origin[1], origin[2], origin)
    assert d[1] == pytest.approx(30.87, abs=0.05)


def test_single_matrix_quaternion_path_equals_the_batch_path():
    rng = np.random.default_rng(3)
    q = rng.normal(size=(300, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    r = frames.quat_to_rot(q)
    batch = frames.rot_to_quat(r)
    one = np.array([frames.rot_to_quat(m) for m in r])
    assert np.allclose(one, batch, atol=1e-12)
    # every branch of Shepperd's method: rotations by pi about x, y, z and identity
    for m in (np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1]), np.eye(3)):
        assert np.allclose(frames.quat_to_rot(frames.rot_to_quat(m)), m)


def test_scalar_paths_equal_the_vectorised_conversions():
    """The per-message plain-float paths are the same maps as the batch ones:
    geodetic -> swarm ENU to 1e-6 m over a 20 km box, and a MAVLink
    quaternion -> ENU/FLU matrix to 1e-12 (incl. non-unit input, which both
    normalise)."""
    rng = np.random.default_rng(7)
    origin = (47.397742, 8.545594, 488.0)
    for _ in range(200):
        lat = origin[0] + rng.uniform(-0.1, 0.1)
        lon = origin[1] + rng.uniform(-0.1, 0.1)
        alt = origin[2] + rng.uniform(-100, 500)
        assert np.allclose(frames.lla_to_enu_one(lat, lon, alt, origin),
                           frames.lla_to_enu(lat, lon, alt, origin), atol=1e-6, rtol=0)
        q = rng.normal(size=4) * rng.uniform(0.5, 2.0)
        assert np.allclose(frames.rot_enu_flu_from_quat_ned_frd_one(*q),
                           frames.rot_enu_flu_from_quat_ned_frd(q), atol=1e-12, rtol=0)


def test_quaternion_from_enu_flu_euler_equals_the_matrix_path():
    """q of (roll, pitch, yaw) in ENU/FLU, straight from the angles, is the
    quaternion of the matrix R_enu_flu = Rz Ry Rx through the frame change."""
    rng = np.random.default_rng(11)
    for _ in range(300):
        e = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi])
        q = frames.quat_ned_frd_from_euler_enu_flu(*e)
        ref = frames.quat_ned_frd_from_rot_enu_flu(frames.euler_zyx_to_rot(e))
        assert q[0] >= 0 and np.allclose(q, ref, atol=1e-12)


# --- the scalar kernels against the batch (numpy) forms ------------------------------------
TOL = dict(rtol=1e-12, atol=1e-12)
DEFAULT_ORIGIN_LLA = (47.397742, 8.545594, 488.0)

def test_scalar_rotation_kernels_match_the_batch_forms():
    """Frame swap, Euler angles and Shepperd's quaternion of the scalar kernels equal
    the numpy batch forms (swap bit-for-bit; the rest to 1e-12) on random attitudes."""
    rng = np.random.default_rng(1)
    # non-unit, either sign of w; identity and pi about x, y, z (each Shepperd branch)
    q = np.concatenate([rng.normal(size=(300, 4)) * rng.uniform(0.5, 2.0, (300, 1)), np.eye(4),
                        [[0.01, 1, 0.02, -0.03], [-1, 0, 0, 1e-3]]])
    r = frames.quat_to_rot(q)
    r_nf = frames.rot_enu_flu_to_ned_frd(r)
    euler, quat = frames.rot_to_euler_zyx(r_nf), frames.rot_to_quat(r_nf)
    for k in range(len(q)):
        m = frames.rot_swap_enu_flu_ned_frd(tuple(r[k].ravel()))
        assert np.array_equal(m, r_nf[k].ravel())
        assert np.array_equal(frames.rot_swap_enu_flu_ned_frd(m), r[k].ravel())   # its own inverse
        np.testing.assert_allclose(frames.rot_to_euler_one(m), euler[k], **TOL)
        np.testing.assert_allclose(frames.rot_to_quat_one(m), quat[k], **TOL)


def test_enu_to_lla_kernel_inverts_the_numpy_lla_to_enu():
    """The geodetic kernel behind enu_to_lla (Bowring) inverts the closed-form
    lla_to_enu to 1e-6 m over +-5 km, around three origins (one at the antimeridian,
    one south), and its single-point form gives the same numbers as the batch."""
    rng = np.random.default_rng(2)
    p = np.concatenate([rng.uniform(-5000, 5000, (200, 3)), np.zeros((1, 3))])
    for origin in (DEFAULT_ORIGIN_LLA, (-33.9, 151.2, 12.0), (0.0, -179.99, 0.0)):
        lla = frames.enu_to_lla(p, origin)
        back = frames.lla_to_enu(lla[:, 0], lla[:, 1], lla[:, 2], origin)
        np.testing.assert_allclose(back, p, rtol=0, atol=1e-6)
        ecef0, m = frames.geodetic_origin(*origin)
        one = np.array([frames.enu_to_lla_one(*x, ecef0, m) for x in p[:20]])
        assert np.array_equal(one, lla[:20])


def test_heading_is_the_zyx_yaw_of_the_attitude():
    """heading_enu_rad(R) is the yaw of euler_zyx_to_rot((roll, pitch, yaw)) for any
    roll and |pitch| < 90 deg; an unknown attitude gives the default."""
    import numpy as np

    from swarmctl.frames import euler_zyx_to_rot, heading_enu_rad
    for roll, pitch, yaw in ((0.0, 0.0, 0.7), (0.3, -0.4, -2.5), (-0.2, 0.5, 3.0)):
        assert abs(heading_enu_rad(euler_zyx_to_rot(np.array([roll, pitch, yaw]))) - yaw) < 1e-12
    assert heading_enu_rad(None) == 0.0 and heading_enu_rad(None, default=None) is None
