"""(27) and its inverse, saturation, and the attitude loop (30)/(35) (Theorem 2)."""
import numpy as np
import pytest

from sitl_bridge import dynamics
from swarmctl.control.thrust import (G_MPS2, ThrustLimits, attitude_to_force,
                                     force_to_attitude, saturate)

M = 0.5


def test_eq27_round_trip_when_unsaturated():
    rng = np.random.default_rng(11)
    u = rng.uniform(-3, 3, size=(500, 3))
    yaw = rng.uniform(-np.pi, np.pi, size=500)
    thrust, euler = force_to_attitude(u, M, yaw)
    # T R e3 - m g e3 == u
    assert np.allclose(attitude_to_force(thrust, euler, M), u, atol=1e-12)


def test_saturation_respects_envelope_and_defines_falling_demand():
    lim = ThrustLimits(0.05 * M * G_MPS2, 2 * M * G_MPS2, np.radians(35))
    rng = np.random.default_rng(12)
    u = rng.uniform(-10 * M * G_MPS2, 10 * M * G_MPS2, size=(2000, 3))
    sat = saturate(u, M, lim)
    f = sat.u_n + np.array([0, 0, M * G_MPS2])
    t = np.linalg.norm(f, axis=1)
    tilt = np.arctan2(np.linalg.norm(f[:, :2], axis=1), f[:, 2])
    assert np.all(t <= 2 * M * G_MPS2 * (1 + 1e-12))
    assert np.all(f[:, 2] >= 0.05 * M * G_MPS2 - 1e-12)
    assert np.all(tilt <= np.radians(35) + 1e-9)
    # where u_z + m g <= 0, (27) has no attitude: the answer is minimum thrust
    falling = u[:, 2] + M * G_MPS2 <= 0
    assert falling.any() and np.allclose(f[falling, 2], 0.05 * M * G_MPS2)
    # horizontal direction is kept
    keep = np.linalg.norm(u[:, :2], axis=1) > 1e-6
    cos = np.einsum("nc,nc->n", sat.u_n[keep, :2], u[keep, :2]) / (
        np.linalg.norm(sat.u_n[keep, :2], axis=1) * np.linalg.norm(u[keep, :2], axis=1) + 1e-300)
    assert np.all((cos > 1 - 1e-9) | (np.linalg.norm(sat.u_n[keep, :2], axis=1) < 1e-9))
    # an in-envelope demand is untouched
    small = np.array([[0.3, -0.2, 0.5]])
    assert np.allclose(saturate(small, M, lim).u_n, small)


def _airframe(n, law):
    return dynamics.AirframeParams(
        mass_kg=np.full(n, M), inertia_kgm2=np.tile([0.003, 0.002, 0.0025], (n, 1)),
        drag_nspm=np.full((n, 3), 0.01), att_kp=np.full(n, 2.0), att_kd=np.full(n, 3.5),
        att_law=law)


@pytest.mark.parametrize("law", ["pd", "finite_time"])
def test_attitude_error_converges_from_random_initial_errors(law):
    """Theorem 2 (and Remark 5): eta_tilde -> 0 under (30)/(35)."""
    rng = np.random.default_rng(13)
    n = 20
    af = _airframe(n, law)
    st = dynamics.initial_state(np.zeros((n, 3)))
    e0 = rng.uniform([-0.6, -0.6, -2.0], [0.6, 0.6, 2.0], size=(n, 3))
    from swarmctl.frames import euler_zyx_to_rot, rot_to_quat
    st = dynamics.RigidBodyState(st.p_enu_m, st.v_enu_mps, rot_to_quat(euler_zyx_to_rot(e0)),
                                 rng.normal(0, 0.3, (n, 3)), np.full(n, M * G_MPS2), st.on_ground)
    target = rng.uniform([-0.3, -0.3, -1], [0.3, 0.3, 1], size=(n, 3))
    err0 = np.abs(st.euler_rad - target).max()
    for _ in range(15000):  # 15 s at 1 kHz; alpha5 = 2, alpha6 = 3.5 are slow gains
        st, _ = dynamics.step_rigid_body(st, np.full(n, M * G_MPS2), target, af, 0.001)
    err = st.euler_rad - target
    err[:, 2] = (err[:, 2] + np.pi) % (2 * np.pi) - np.pi
    assert err0 > 0.3
    assert np.abs(err).max() < 2e-3
