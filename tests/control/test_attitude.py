"""The attitude loop (30)/(35) and its kinematics, checked against rigid-body kinematics.

Euler angles are ZYX (roll, pitch, yaw) of R_enu_flu; omega is the body rate, so
R' = R [omega]x. Phi maps omega to eta_dot, Psi = Phi^-1, Psi_dot is d/dt Psi along
eta_dot. (30) is designed so that, with the rigid body J omega' + omega x J omega = tau,
the attitude error obeys eta_dd = -kp eta_tilde - kd (eta_dot - eta_dot_des) + eta_dd_des
(and (35) the same with sig^zeta1 / sig^zeta2, zeta2 = 2 zeta1 / (1 + zeta1), Remark 5):
every expected value below is that closed-loop law, or finite differences of the
kinematics, never the module's output.
"""
import math

import numpy as np
import pytest

from swarmctl.control.attitude import (as_kernel_array, attitude_error, attitude_torque,
                                       euler_rate_matrix, euler_rate_matrix_inv,
                                       euler_rate_matrix_inv_dot, sig, wrap_angle)
from swarmctl.frames import euler_zyx_to_rot, rot_to_euler_zyx

J = np.array([0.003, 0.002, 0.0025])


def _expm_skew(phi):
    """Rodrigues: exp([phi]x)."""
    th = float(np.linalg.norm(phi))
    k = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]])
    if th < 1e-15:
        return np.eye(3) + k
    return np.eye(3) + math.sin(th) / th * k + (1 - math.cos(th)) / th ** 2 * k @ k


def _euler_along(eta0, omega0, omega_dot, t):
    """Euler angles at t of a body at eta0 turning at omega0 + omega_dot t (body rates)."""
    r = euler_zyx_to_rot(np.asarray(eta0, float)) @ _expm_skew(omega0 * t + 0.5 * omega_dot * t * t)
    return rot_to_euler_zyx(r)


def _rates_by_difference(eta0, omega0, omega_dot, h=1e-4):
    e_m, e_0, e_p = (_euler_along(eta0, omega0, omega_dot, t) for t in (-h, 0.0, h))
    return (e_p - e_m) / (2 * h), (e_p - 2 * e_0 + e_m) / (h * h)


STATES = [((0.3, -0.2, 1.0), (0.4, -0.7, 0.9)),
          ((-0.5, 0.4, -2.5), (-1.1, 0.3, -0.6)),
          ((0.05, 0.6, 3.0), (0.2, 0.8, 0.0))]


def test_level_attitude_has_identity_kinematics():
    """At roll = pitch = 0 the body rates are the Euler rates: Phi = Psi = I."""
    assert np.array_equal(euler_rate_matrix([0.0, 0.0, 0.7]), np.eye(3))
    assert np.array_equal(euler_rate_matrix_inv([0.0, 0.0, -0.7]), np.eye(3))


@pytest.mark.parametrize("eta, omega", STATES)
def test_phi_maps_body_rates_to_euler_rates(eta, omega):
    """eta_dot = Phi(eta) omega, with eta_dot from finite differences of R' = R [omega]x."""
    eta_dot, _ = _rates_by_difference(eta, np.array(omega), np.zeros(3))
    assert np.allclose(euler_rate_matrix(eta) @ omega, eta_dot, atol=1e-7)


@pytest.mark.parametrize("eta, omega", STATES)
def test_psi_is_the_inverse_of_phi(eta, omega):
    """Psi Phi = I (Psi = Phi^-1 for |pitch| < 90 deg)."""
    assert np.allclose(euler_rate_matrix_inv(eta) @ euler_rate_matrix(eta), np.eye(3), atol=1e-12)
    eta_dot, _ = _rates_by_difference(eta, np.array(omega), np.zeros(3))
    assert np.allclose(euler_rate_matrix_inv(eta) @ eta_dot, omega, atol=1e-7)


@pytest.mark.parametrize("eta, omega", STATES)
def test_psi_dot_is_the_time_derivative_of_psi(eta, omega):
    """Psi_dot(eta, eta_dot) = (Psi(eta + h eta_dot) - Psi(eta - h eta_dot)) / 2h; yaw and
    the yaw rate do not enter."""
    eta, rate = np.array(eta), np.array(omega)
    h = 1e-6
    num = (euler_rate_matrix_inv(eta + h * rate) - euler_rate_matrix_inv(eta - h * rate)) / (2 * h)
    got = euler_rate_matrix_inv_dot(eta, rate)
    assert np.allclose(got, num, atol=1e-8)
    other = euler_rate_matrix_inv_dot(eta + [0, 0, 1.0], rate + [0, 0, 5.0])
    assert np.allclose(other, got, atol=1e-15)


def test_batches_broadcast_the_angles_against_the_rates():
    """A (2,3) batch of angles with one (3,) rate gives one matrix per row, each the
    matrix of that row alone."""
    eta = np.array([[0.3, -0.2, 1.0], [-0.5, 0.4, -2.5]])
    rate = np.array([0.4, -0.7, 0.9])
    batch = euler_rate_matrix_inv_dot(eta, rate)
    assert batch.shape == (2, 3, 3)
    for k in range(2):
        assert np.allclose(batch[k], euler_rate_matrix_inv_dot(eta[k], rate), atol=0)
    assert euler_rate_matrix(eta).shape == (2, 3, 3)


@pytest.mark.parametrize("a, want", [(math.radians(350), math.radians(-10)),
                                     (math.radians(-350), math.radians(10)),
                                     (0.5, 0.5), (-0.5, -0.5), (math.pi, math.pi),
                                     (-math.pi, math.pi), (3 * math.pi, math.pi),
                                     (2 * math.pi, 0.0)])
def test_wrap_angle_is_into_minus_pi_exclusive_to_pi_inclusive(a, want):
    """(-pi, pi]: 350 deg is -10 deg, -pi is pi, a full turn is 0."""
    assert wrap_angle(a) == pytest.approx(want, abs=1e-12)
    assert isinstance(wrap_angle(a), float)
    assert np.allclose(wrap_angle(np.array([a, a])), [want, want], atol=1e-12)


def test_sig_is_sign_times_power_of_the_magnitude():
    """sig^zeta(x) = sign(x) |x|^zeta: sig^0.5(4) = 2, sig^0.5(-4) = -2, sig(0) = 0,
    sig^2(-3) = -9."""
    assert sig(4.0, 0.5) == pytest.approx(2.0)
    assert sig(-4.0, 0.5) == pytest.approx(-2.0)
    assert sig(0.0, 0.5) == 0.0
    assert np.allclose(sig(np.array([-3.0, 3.0]), 2.0), [-9.0, 9.0])


def test_attitude_error_wraps_only_the_yaw():
    """eta_tilde = eta - eta_des, the yaw difference wrapped: 175 deg minus -175 deg is
    -10 deg; roll and pitch differences are not wrapped."""
    e = attitude_error([0.3, -0.1, math.radians(175)], [-0.2, 0.4, math.radians(-175)])
    assert np.allclose(e, [0.5, -0.5, math.radians(-10)], atol=1e-12)
    e2 = attitude_error([[3.0, 0.0, 0.0], [0.0, 0.0, 0.0]], [-3.0, 0.0, 0.0])
    assert np.allclose(e2, [[6.0, 0.0, 0.0], [3.0, 0.0, 0.0]], atol=1e-12)


def _closed_loop_accel(eta, omega, tau):
    """eta_dd of the rigid body J omega' + omega x J omega = tau at (eta, omega), by
    finite differences of the kinematics."""
    omega = np.asarray(omega, float)
    omega_dot = (tau - np.cross(omega, J * omega)) / J
    return _rates_by_difference(eta, omega, omega_dot)


@pytest.mark.parametrize("eta, omega", STATES)
def test_pd_law_30_gives_the_linear_error_dynamics(eta, omega):
    """(30): eta_dd = -kp (eta - eta_des) - kd (eta_dot - eta_dot_des) + eta_dd_des."""
    kp, kd = 2.0, 3.5
    des = np.array([0.1, 0.2, -0.3])
    rd, ad = np.array([0.3, -0.1, 0.2]), np.array([-0.4, 0.5, 0.6])
    tau = attitude_torque(eta, omega, des, J, kp, kd, law="pd",
                          euler_rate_des_rps=rd, euler_acc_des_rps2=ad)
    eta_dot, eta_dd = _closed_loop_accel(eta, omega, tau)
    err = np.array(eta) - des
    err[2] = (err[2] + math.pi) % (2 * math.pi) - math.pi
    assert np.allclose(eta_dd, -kp * err - kd * (eta_dot - rd) + ad, atol=2e-5)


@pytest.mark.parametrize("eta, omega", STATES)
def test_finite_time_law_35_gives_the_sig_error_dynamics(eta, omega):
    """(35): eta_dd = -kp sig^z1(e) - kd sig^z2(e_dot) + eta_dd_des, z2 = 2 z1/(1 + z1)
    (zeta1 = 0.6: zeta2 = 0.75)."""
    kp, kd, z1 = 2.0, 3.5, 0.6
    des = np.array([0.1, 0.2, -0.3])
    ad = np.array([-0.4, 0.5, 0.6])
    tau = attitude_torque(eta, omega, des, J, kp, kd, law="finite_time", zeta1=z1,
                          euler_acc_des_rps2=ad)
    eta_dot, eta_dd = _closed_loop_accel(eta, omega, tau)
    err = np.array(eta) - des
    err[2] = (err[2] + math.pi) % (2 * math.pi) - math.pi

    def sg(x, z):
        return np.sign(x) * np.abs(x) ** z
    assert np.allclose(eta_dd, -kp * sg(err, 0.6) - kd * sg(eta_dot, 0.75) + ad, atol=2e-5)


def test_pd_torque_at_level_hover_is_the_inertia_times_the_pd_acceleration():
    """Level, not turning, desired rates and accelerations zero: Psi = I and
    tau = -kp J eta_tilde (hand-worked: kp = 2, J = (3, 2, 2.5) g m^2, desired
    (-0.1, 0.2, -0.3) rad, error (0.1, -0.2, 0.3) rad -> (-0.6, 0.8, -1.5) mN m)."""
    tau = attitude_torque([0, 0, 0], [0, 0, 0], [-0.1, 0.2, -0.3], J, 2.0, 3.5)
    assert np.allclose(tau, [-0.0006, 0.0008, -0.0015], atol=1e-15)


def test_gyroscopic_term_is_omega_cross_j_omega():
    """Level, on the desired attitude, omega = (1, 2, 0) rad/s, kd = 3: eta_dot = omega,
    Psi_dot eta_dot = (0, 0, -2), omega x J omega = (0, 0, 1*0.004 - 2*0.003) = (0, 0, -0.002):
    tau = (0.003 (-3), 0.002 (-6), 0.0025 (-2) - 0.002) = (-0.009, -0.012, -0.007)."""
    tau = attitude_torque([0, 0, 0], [1.0, 2.0, 0.0], [0, 0, 0], J, 2.0, 3.0)
    assert np.allclose(tau, [-0.009, -0.012, -0.007], atol=1e-15)


def test_the_default_law_is_pd_and_the_default_zeta1_is_0_8():
    """law defaults to "pd"; an unknown name falls back to it; finite_time's zeta1
    defaults to 0.8 (zeta2 = 1.6/1.8)."""
    args = ([0.2, -0.3, 0.4], [0.5, -0.2, 0.1], [0, 0, 0], J, 2.0, 3.5)
    pd = attitude_torque(*args)
    assert np.allclose(attitude_torque(*args, law="pd"), pd, atol=0)
    assert np.allclose(attitude_torque(*args, law="no such law"), pd, atol=0)
    ft = attitude_torque(*args, law="finite_time")
    assert np.allclose(attitude_torque(*args, law="finite_time", zeta1=0.8), ft, atol=0)
    assert not np.allclose(ft, pd)


def test_torque_batches_broadcast_gains_and_states():
    """(2,3) states with per-vehicle gains: each row is that vehicle's torque alone."""
    eta = np.array([[0.3, -0.2, 1.0], [-0.5, 0.4, -2.5]])
    omega = np.array([[0.4, -0.7, 0.9], [-1.1, 0.3, -0.6]])
    kp, kd = np.array([2.0, 5.0]), np.array([3.5, 1.0])
    out = attitude_torque(eta, omega, [0.1, 0.0, 0.0], J, kp, kd)
    assert out.shape == (2, 3)
    for k in range(2):
        assert np.allclose(out[k], attitude_torque(eta[k], omega[k], [0.1, 0.0, 0.0], J,
                                                   kp[k], kd[k]), atol=0)


def test_as_kernel_array_reuses_a_fitting_array_and_copies_otherwise():
    """A writeable float64 C-contiguous array of the shape is passed through; a read-only
    view, another dtype or a scalar become a fresh writeable copy of that shape."""
    a = np.zeros((2, 3))
    assert as_kernel_array(a, (2, 3)) is a
    view = np.broadcast_to(np.ones(3), (2, 3))
    out = as_kernel_array(view, (2, 3))
    assert out is not view and out.flags.writeable and out.flags.c_contiguous
    assert np.array_equal(out, np.ones((2, 3)))
    ints = np.zeros((2, 3), dtype=np.int64)
    assert as_kernel_array(ints, (2, 3)).dtype == np.float64
    assert as_kernel_array(a.T, (3, 2)) is not a
    assert as_kernel_array(a.T.copy(order="F"), (3, 2)).flags.c_contiguous
    ro = np.zeros((2, 3))
    ro.flags.writeable = False
    assert as_kernel_array(ro, (2, 3)) is not ro
    assert as_kernel_array(ro.astype(np.float32), (2, 3)).dtype == np.float64
    assert np.array_equal(as_kernel_array(2.0, (2,)), [2.0, 2.0])


def test_elementwise_functions_keep_the_shape_of_a_2d_input():
    """wrap_angle and sig of a (2, 2) array: (2, 2), each entry its own value."""
    a = np.array([[math.radians(350), 0.5], [-0.5, 3 * math.pi]])
    assert wrap_angle(a) == pytest.approx(np.array([[math.radians(-10), 0.5],
                                                    [-0.5, math.pi]]), abs=1e-12)
    assert sig(np.array([[4.0, -9.0], [0.0, 1.0]]), 0.5) == pytest.approx(
        np.array([[2.0, -3.0], [0.0, 1.0]]))


def test_one_attitude_broadcasts_against_a_batch_of_rates_or_desired_attitudes():
    """(3,) angles with (2, 3) rates: two Psi_dot matrices; (3,) attitude with (2, 3)
    desired ones: two errors; a (2, 2, 3) batch keeps its shape."""
    eta = np.array([0.3, -0.2, 1.0])
    rates = np.array([[0.4, -0.7, 0.9], [-1.1, 0.3, -0.6]])
    out = euler_rate_matrix_inv_dot(eta, rates)
    assert out.shape == (2, 3, 3)
    assert np.allclose(out[1], euler_rate_matrix_inv_dot(eta, rates[1]), atol=0)
    err = attitude_error(eta, np.array([[0.0, 0.0, 0.0], [0.3, -0.2, 1.0]]))
    assert err == pytest.approx(np.array([[0.3, -0.2, 1.0], [0.0, 0.0, 0.0]]), abs=1e-15)
    big = attitude_error(np.zeros((2, 2, 3)), [0.1, 0.0, 0.0])
    assert big.shape == (2, 2, 3) and np.allclose(big[..., 0], -0.1)


def test_torque_shape_comes_from_the_gains_and_the_states_alike():
    """Scalar gains with (2, 3) states: (2, 3); (2,) kp or (2,) kd with single (3,) states:
    (2, 3), the rows differing only by the gain; a (2, 2, 3) batch keeps its shape."""
    args = ([0.1, -0.2, 0.3], [0.5, -0.2, 0.1], [0.0, 0.0, 0.0], J)
    eta = np.array([[0.3, -0.2, 1.0], [-0.5, 0.4, -2.5]])
    out = attitude_torque(eta, np.zeros((2, 3)), [0, 0, 0], J, 2.0, 3.5)
    assert out.shape == (2, 3)
    assert np.allclose(out[1], attitude_torque(eta[1], [0, 0, 0], [0, 0, 0], J, 2.0, 3.5), atol=0)
    by_kp = attitude_torque(*args, np.array([2.0, 4.0]), 3.5)
    assert by_kp.shape == (2, 3)
    assert np.allclose(by_kp[1], attitude_torque(*args, 4.0, 3.5), atol=0)
    by_kd = attitude_torque(*args, 2.0, np.array([3.5, 1.0]))
    assert by_kd.shape == (2, 3)
    assert np.allclose(by_kd[1], attitude_torque(*args, 2.0, 1.0), atol=0)
    grid = attitude_torque(np.zeros((2, 2, 3)), np.zeros((2, 2, 3)), [0.1, 0, 0], J,
                           np.full((2, 2), 2.0), 3.5)
    assert grid.shape == (2, 2, 3) and np.allclose(grid[..., 0], 2.0 * 0.1 * J[0])
