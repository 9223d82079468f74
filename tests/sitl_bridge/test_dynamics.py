"""Physical checks of the full model (1)+(4)-(5) (numba kernel of sitl_bridge.dynamics)."""
import numpy as np
import pytest

from sitl_bridge import dynamics
from swarmctl.control.attitude import attitude_torque
from swarmctl.control.thrust import force_to_attitude
from swarmctl.frames import euler_zyx_to_rot, quat_to_rot, rot_to_euler_zyx, rot_to_quat

G = dynamics.G_MPS2
M = 0.5
DT = 0.001


def _airframe(n, **kw):
    base = dict(mass_kg=np.full(n, M), inertia_kgm2=np.tile([0.003, 0.002, 0.0025], (n, 1)),
                drag_nspm=np.full((n, 3), 0.01), att_kp=np.full(n, 400.0),
                att_kd=np.full(n, 40.0))
    base.update(kw)
    return dynamics.AirframeParams(**base)


def _run(st, thrust, euler_des, af, seconds, dt=DT):
    return dynamics.step_rigid_body_n(st, thrust, euler_des, af, dt, int(round(seconds / dt)))


def _random_state(rng, n, z=0.3):
    q = rot_to_quat(euler_zyx_to_rot(rng.uniform(-0.5, 0.5, (n, 3)))) * 1.01  # not unit
    return dynamics.RigidBodyState(rng.uniform(-1, 1, (n, 3)) + [0, 0, z], rng.normal(0, 1, (n, 3)),
                                   q, rng.normal(0, 1, (n, 3)), rng.uniform(2, 8, n),
                                   np.zeros(n, bool))


@pytest.mark.parametrize("lag", [False, True])
def test_hover_equilibrium_stays_put(lag):
    n = 4
    af = _airframe(n, thrust_tau_s=np.full(n, 0.02) if lag else None)
    p0 = np.array([[0, 0, 10.0], [5, 1, 3], [-2, 7, 1], [0, 0, 100]])
    yaw = np.array([0.0, 1.0, -2.5, 3.0])
    st = dynamics.initial_state(p0, yaw_rad=yaw, hover_thrust_n=M * G)
    des = np.zeros((n, 3))
    des[:, 2] = yaw
    st, tau = _run(st, np.full(n, M * G), des, af, 2.0)
    assert np.abs(st.p_enu_m - p0).max() < 1e-9
    assert np.abs(st.v_enu_mps).max() < 1e-9
    assert np.abs(st.omega_flu_rps).max() < 1e-9
    assert np.abs(tau).max() < 1e-9
    assert np.allclose(st.euler_rad, des, atol=1e-9)
    assert np.allclose(st.thrust_n, M * G)


def test_free_fall_accelerates_at_g():
    n = 2
    drag = np.array([[0.0, 0.0, 0.0], [0.01, 0.01, 0.01]])
    af = _airframe(n, drag_nspm=drag)
    st = dynamics.initial_state(np.array([[0, 0, 100.0], [3, 0, 100.0]]))
    t = 1.0
    st, _ = _run(st, np.zeros(n), np.zeros((n, 3)), af, t)
    # no drag: exact constant acceleration (RK4 is exact for it)
    assert st.v_enu_mps[0, 2] == pytest.approx(-G * t, abs=1e-9)
    assert st.p_enu_m[0, 2] == pytest.approx(100.0 - 0.5 * G * t * t, abs=1e-9)
    # small linear drag: v = -(m g / d)(1 - exp(-d t / m))
    d = drag[1, 2]
    v_exact = -(M * G / d) * (1 - np.exp(-d * t / M))
    assert st.v_enu_mps[1, 2] == pytest.approx(v_exact, rel=1e-9)
    assert abs(v_exact + G * t) < 0.02 * G * t           # drag is small
    assert np.abs(st.v_enu_mps[:, :2]).max() < 1e-12
    assert np.abs(st.euler_rad).max() < 1e-12


def test_tilted_thrust_of_eq27_matches_point_mass_model():
    """Level start, (27) setpoint for a horizontal u; once the attitude has settled
    the vehicle accelerates like (3): along u with magnitude |u|/m (drag ~0)."""
    rng = np.random.default_rng(3)
    n = 6
    af = _airframe(n, drag_nspm=np.full((n, 3), 1e-5))
    ang = rng.uniform(-np.pi, np.pi, n)
    mag = rng.uniform(0.3, 2.0, n)
    u = np.stack([mag * np.cos(ang), mag * np.sin(ang), rng.uniform(-0.5, 0.5, n)], axis=-1)
    yaw = rng.uniform(-np.pi, np.pi, n)
    thrust, des = force_to_attitude(u, M, yaw)
    st = dynamics.initial_state(np.zeros((n, 3)) + [0, 0, 50], yaw_rad=yaw, hover_thrust_n=M * G)
    st, _ = _run(st, thrust, des, af, 1.0)              # settle (alpha5 = 400, alpha6 = 40)
    err = st.euler_rad - des
    err[:, 2] = (err[:, 2] + np.pi) % (2 * np.pi) - np.pi
    assert np.abs(err).max() < 1e-6
    p_pm, v_pm = st.p_enu_m.copy(), st.v_enu_mps.copy()
    v1 = st.v_enu_mps.copy()
    st, _ = _run(st, thrust, des, af, 1.0)
    for _ in range(1000):
        p_pm, v_pm = dynamics.step_point_mass(p_pm, v_pm, u, af, DT)
    assert np.allclose(st.v_enu_mps, v_pm, atol=1e-6)
    assert np.allclose(st.p_enu_m, p_pm, atol=1e-6)
    acc = st.v_enu_mps - v1                               # mean acceleration over 1 s
    cos = np.einsum("nc,nc->n", acc, u) / (np.linalg.norm(acc, axis=1) * np.linalg.norm(u, axis=1))
    assert np.all(cos > 1 - 1e-6)
    assert np.allclose(np.linalg.norm(acc, axis=1), np.linalg.norm(u, axis=1) / M, rtol=1e-3)


def test_ground_contact_rests_level_and_lifts_off_above_weight():
    n = 3
    af = _airframe(n, ground_z_m=0.0, thrust_tau_s=np.full(n, 0.02),
                   thrust_max_n=np.full(n, 4 * M * G))
    e0 = np.array([[0.3, -0.2, 0.7], [-0.4, 0.1, -1.0], [0.0, 0.0, 0.0]])
    st0 = dynamics.initial_state(np.array([[0, 0, 0.5], [3, 0, 2.0], [6, 0, 0.0]]))
    st = dynamics.RigidBodyState(st0.p_enu_m, st0.v_enu_mps, rot_to_quat(euler_zyx_to_rot(e0)),
                                 np.array([[1.0, -2, 0.5], [0, 1, 0], [0, 0, 0]]),
                                 np.full(n, 0.5 * M * G), st0.on_ground)
    thrust = np.array([0.5, 0.9, 0.5]) * M * G           # below the weight
    des = np.array([[0.2, 0.1, 0.0], [0.0, -0.3, 0.0], [0.0, 0.0, 0.0]])  # asks for tilt
    st, _ = _run(st, thrust, des, af, 3.0)
    assert np.all(st.on_ground)
    assert np.all(st.p_enu_m[:, 2] == 0.0)
    assert np.all(st.v_enu_mps == 0.0) and np.all(st.omega_flu_rps == 0.0)
    assert np.abs(st.euler_rad[:, :2]).max() < 1e-12    # level on its skids
    for _ in range(50):                                   # and stays there
        st, _ = dynamics.step_rigid_body(st, thrust, des, af, DT)
        assert np.all(st.on_ground) and np.all(st.p_enu_m[:, 2] == 0.0)
        assert np.abs(st.euler_rad[:, :2]).max() < 1e-12
    # above the weight it lifts off
    st, _ = _run(st, np.full(n, 1.5 * M * G), np.zeros((n, 3)), af, 1.0)
    assert not np.any(st.on_ground) and np.all(st.p_enu_m[:, 2] > 0.5)


@pytest.mark.parametrize("variant", range(4))
def test_step_n_equals_n_single_steps(variant):
    rng = np.random.default_rng(20 + variant)
    n = 12
    af = _airframe(
        n, att_kp=rng.uniform(5, 400, n), att_kd=rng.uniform(3, 40, n),
        att_law="finite_time" if variant % 2 else "pd",
        thrust_max_n=rng.uniform(5, 15, n) if variant >= 1 else None,
        thrust_tau_s=rng.uniform(0.01, 0.05, n) if variant >= 2 else None,
        torque_max_nm=rng.uniform(0.01, 0.1, (n, 3)) if variant >= 3 else None,
        ground_z_m=0.0 if variant >= 2 else None)
    st = _random_state(rng, n, z=0.0)                   # about half start at/below ground
    tc, des = rng.uniform(-1, 12, n), rng.uniform(-0.4, 0.4, (n, 3))
    one, seen_ground = st, False
    for _ in range(37):
        one, tau_one = dynamics.step_rigid_body(one, tc, des, af, 0.002)
        seen_ground |= bool(one.on_ground.any())
    many, tau_many = dynamics.step_rigid_body_n(st, tc, des, af, 0.002, 37)
    for f in ("p_enu_m", "v_enu_mps", "q_enu_flu", "omega_flu_rps", "thrust_n"):
        assert np.allclose(getattr(one, f), getattr(many, f), rtol=0, atol=1e-13), f
    assert np.array_equal(one.on_ground, many.on_ground)
    assert np.allclose(tau_one, tau_many, rtol=0, atol=1e-13)
    assert seen_ground == (variant >= 2)                 # contact was exercised
    # inputs are not modified
    assert np.allclose(np.linalg.norm(st.q_enu_flu, axis=1), 1.01)


def test_torque_is_eq30_of_the_start_state_and_optional_limits():
    rng = np.random.default_rng(7)
    n = 9
    st = _random_state(rng, n, z=20)
    des = rng.uniform(-0.4, 0.4, (n, 3))
    af = _airframe(n, att_law="finite_time")
    _, tau = dynamics.step_rigid_body(st, np.full(n, M * G), des, af, DT)
    ref = attitude_torque(st.euler_rad, st.omega_flu_rps, des, af.inertia_kgm2, af.att_kp,
                          af.att_kd, "finite_time", af.att_zeta1)
    assert np.allclose(tau, ref, rtol=1e-12, atol=1e-15)
    lim = np.full((n, 3), 0.01)
    _, tau_lim = dynamics.step_rigid_body(st, np.full(n, M * G), des,
                                          _airframe(n, att_law="finite_time", torque_max_nm=lim),
                                          DT)
    assert np.allclose(tau_lim, np.clip(ref, -lim, lim))
    # thrust_max_n clips the command to [0, T_max]; without it the command is used as is
    tc = np.linspace(-5, 20, n)
    st1, _ = dynamics.step_rigid_body(st, tc, des, _airframe(n, thrust_max_n=np.full(n, 10.0)), DT)
    assert np.allclose(st1.thrust_n, np.clip(tc, 0, 10))
    st2, _ = dynamics.step_rigid_body(st, tc, des, _airframe(n), DT)
    assert np.allclose(st2.thrust_n, tc)


def test_torque_free_spin_conserves_angular_momentum():
    """torque_max_nm = 0 switches the inner loop off: the free rigid body keeps
    |J omega| (and the world-frame J omega) over 1 s."""
    n = 3
    j = np.array([[0.003, 0.002, 0.0025], [0.01, 0.02, 0.03], [0.002, 0.002, 0.004]])
    af = _airframe(n, inertia_kgm2=j, torque_max_nm=np.zeros((n, 3)))
    st0 = dynamics.initial_state(np.zeros((n, 3)) + [0, 0, 100])
    w0 = np.array([[3.0, 1.0, 5.0], [0.5, 4.0, -1.0], [6.0, 0.1, 2.0]])
    st = dynamics.RigidBodyState(st0.p_enu_m, st0.v_enu_mps, st0.q_enu_flu, w0,
                                 np.zeros(n), st0.on_ground)
    h0_body = j * w0
    h0_world = np.einsum("nij,nj->ni", st.r_enu_flu, h0_body)
    e0 = np.einsum("nc,nc->n", w0, h0_body)
    st, tau = _run(st, np.zeros(n), np.zeros((n, 3)), af, 1.0)
    assert np.all(tau == 0.0)
    h1_body = j * st.omega_flu_rps
    assert np.allclose(np.linalg.norm(h1_body, axis=1), np.linalg.norm(h0_body, axis=1),
                       rtol=1e-6, atol=0)
    assert np.allclose(np.einsum("nc,nc->n", st.omega_flu_rps, h1_body), e0, rtol=1e-6, atol=0)
    assert np.abs(st.omega_flu_rps - w0).max() > 0.1     # it does tumble (asymmetric J)
    h1_world = np.einsum("nij,nj->ni", st.r_enu_flu, h1_body)
    assert np.allclose(h1_world, h0_world, rtol=0, atol=1e-6 * np.abs(h0_world).max())


def test_kernel_euler_matches_frames():
    rng = np.random.default_rng(9)
    q = rng.normal(size=(2000, 4)) * rng.uniform(0.5, 2, (2000, 1))
    ref = rot_to_euler_zyx(quat_to_rot(q))
    got = np.array([dynamics._quat_to_euler(*row) for row in q])
    assert np.allclose(got, ref, atol=1e-12)


def test_wind_acceleration_adds_to_the_motion_exactly_for_a_constant_input():
    """A constant external acceleration a (the wind's force / m) on a hovering vehicle with
    no drag: v = a t and p = p0 + a t^2 / 2 exactly (the split step is exact for a constant
    input), attitude untouched; per vehicle."""
    n = 2
    af = _airframe(n, drag_nspm=np.zeros((n, 3)))
    st = dynamics.initial_state([[0, 0, 50.0], [10, 0, 50.0]], hover_thrust_n=M * G)
    a = np.array([[1.0, -0.5, 0.2], [-0.3, 0.0, -0.1]])
    t = 0.4
    st, _ = dynamics.step_rigid_body_n(st, np.full(n, M * G), np.zeros((n, 3)), af, 0.002,
                                       200, accel_ext_enu_mps2=a)
    assert st.v_enu_mps == pytest.approx(a * t, abs=1e-12)
    assert st.p_enu_m == pytest.approx(np.array([[0, 0, 50.0], [10, 0, 50.0]]) + 0.5 * a * t * t,
                                       abs=1e-12)
    assert np.abs(st.euler_rad).max() < 1e-12


def test_autopilot_loops_restart_on_the_ground_and_keep_their_state_in_flight():
    """A px4 vehicle resting on the ground (thrust below its weight) has its controller
    state cleared every step (PX4 resets its integrators while landed); airborne, the state
    persists (initialised flag set) and n steps equal n single steps."""
    from swarmctl.config import AirframeCfg
    cfg = AirframeCfg.model_validate("px4-sih")
    def params(ground):
        return dynamics.AirframeParams(
            mass_kg=np.array([cfg.mass_kg]), inertia_kgm2=np.array([cfg.inertia_kgm2]),
            drag_nspm=np.array([cfg.drag_nspm]), att_kp=np.array([cfg.att_kp]),
            att_kd=np.array([cfg.att_kd]), att_law="px4", torque_max_nm=np.array([cfg.torque_max_nm]),
            inner_gains=(cfg.inner_gains(),), ground_z_m=ground)
    des = np.array([[0.1, -0.05, 0.2]])
    st = dynamics.initial_state([[0, 0, 0.0]])
    landed, _ = dynamics.step_rigid_body_n(st, [0.3 * cfg.mass_kg * G], des, params(0.0), 0.002, 5)
    assert landed.on_ground[0] and not landed.ctrl.any()
    assert landed.p_enu_m[~landed.on_ground].shape == (0, 3)    # a boolean mask
    st = dynamics.initial_state([[0, 0, 20.0]], hover_thrust_n=cfg.mass_kg * G)
    one = st
    for _ in range(6):
        one, _ = dynamics.step_rigid_body(one, [cfg.mass_kg * G], des, params(None), 0.002)
    many, _ = dynamics.step_rigid_body_n(st, [cfg.mass_kg * G], des, params(None), 0.002, 6)
    assert one.ctrl[0, 28] == 1.0 and np.abs(one.ctrl[0, :3]).max() > 0
    assert np.allclose(one.ctrl, many.ctrl, rtol=0, atol=1e-15)
    # a fresh state row given as integer zeros is the fresh state (None)
    given = dynamics.RigidBodyState(*(getattr(st, f) for f in (
        "p_enu_m", "v_enu_mps", "q_enu_flu", "omega_flu_rps", "thrust_n", "on_ground")),
        ctrl=np.zeros((1, 32), int))
    again, _ = dynamics.step_rigid_body_n(given, [cfg.mass_kg * G], des, params(None), 0.002, 6)
    assert np.allclose(again.ctrl, many.ctrl, rtol=0, atol=1e-15)
    assert np.allclose(one.q_enu_flu, many.q_enu_flu, rtol=0, atol=1e-15)


def test_law_codes_and_refusals():
    """att_law by name for all vehicles or one per vehicle; a wrong count, an unknown law,
    n_steps < 1 are refused with the reason."""
    assert dynamics.law_codes("px4", 2).tolist() == [2, 2]
    assert dynamics.law_codes(("pd", "finite_time", "px4", "ardupilot"), 4).tolist() == [0, 1, 2, 3]
    assert dynamics.law_codes("pd", 1).dtype == np.int64
    with pytest.raises(ValueError, match="2 laws for 3 vehicles"):
        dynamics.law_codes(("pd", "pd"), 3)
    with pytest.raises(ValueError, match="att_law 'lqr': one of pd, finite_time, px4, ardupilot"):
        dynamics.law_codes("lqr", 1)
    with pytest.raises(ValueError, match="n_steps must be >= 1, got 0"):
        dynamics.step_rigid_body_n(dynamics.initial_state([[0, 0, 1.0]]), [M * G], [[0, 0, 0]],
                                   _airframe(1), DT, 0)


def test_initial_state_and_with_thrust():
    """Level at the given positions with the given velocity, heading yaw (q = (cos yaw/2,
    0, 0, sin yaw/2)), thrust the hover thrust (broadcast) or 0; with_thrust copies."""
    st = dynamics.initial_state([[1, 2, 3], [4, 5, 6]], v_enu_mps=[[1, 0, 0], [0, -1, 2]],
                                yaw_rad=[0.5, -1.0], hover_thrust_n=4.0)
    assert st.p_enu_m.tolist() == [[1, 2, 3], [4, 5, 6]]
    assert st.v_enu_mps.tolist() == [[1, 0, 0], [0, -1, 2]]
    assert st.q_enu_flu == pytest.approx(np.array([[np.cos(0.25), 0, 0, np.sin(0.25)],
                                                   [np.cos(-0.5), 0, 0, np.sin(-0.5)]]))
    assert st.thrust_n.tolist() == [4.0, 4.0] and st.ctrl is None
    assert not st.on_ground.any() and not st.omega_flu_rps.any()
    assert st.p_enu_m[~st.on_ground].shape == (2, 3)           # on_ground is a boolean mask
    st = dynamics.initial_state([[0, 0, 0]], hover_thrust_n=5)
    st.thrust_n[0] += 0.5
    assert st.thrust_n.tolist() == [5.5]
    st0 = dynamics.initial_state([[0, 0, 0]])
    assert st0.thrust_n.tolist() == [0.0] and st0.q_enu_flu.tolist() == [[1, 0, 0, 0]]
    thr = np.array([2.5])
    st1 = dynamics.with_thrust(st0, thr)
    thr[0] = 9.0
    assert st1.thrust_n.tolist() == [2.5] and st0.thrust_n.tolist() == [0.0]


def test_linear_drag_decays_each_axis_at_its_own_rate():
    """At hover (thrust m g, level), (1): m v' = -D v per axis: v = v0 exp(-d t / m), the
    distance flown v0 m / d (1 - exp(-d t / m)); D differs per axis."""
    d = np.array([[0.2, 0.05, 0.1]])
    af = _airframe(1, drag_nspm=d)
    v0 = np.array([[3.0, -2.0, 1.0]])
    st = dynamics.initial_state([[0, 0, 100.0]], v_enu_mps=v0, hover_thrust_n=M * G)
    t = 0.5
    st, _ = _run(st, [M * G], [[0, 0, 0]], af, t)
    k = np.exp(-d[0] * t / M)
    # the vertical axis also feels the weight balanced by thrust: the same law
    assert st.v_enu_mps[0] == pytest.approx(v0[0] * k, rel=1e-9)
    assert st.p_enu_m[0] == pytest.approx([0, 0, 100.0] + v0[0] * M / d[0] * (1 - k), rel=1e-9)


def test_a_saturated_torque_spins_the_body_up_at_tau_over_j():
    """A large attitude error about one body axis, either sign, torque clipped at
    +-torque_max: J omega' = tau_max (no gyroscopic term while one axis spins), omega =
    tau / J t and the angle tau / J t^2 / 2; each axis with its own J and limit."""
    j = np.array([0.003, 0.002, 0.0025])
    tq = np.array([0.01, 0.02, 0.005])
    af = _airframe(6, torque_max_nm=np.tile(tq, (6, 1)))
    st = dynamics.initial_state(np.zeros((6, 3)) + [0, 0, 100], hover_thrust_n=M * G)
    des = np.vstack([np.eye(3), -np.eye(3)])
    t = 0.01
    st, tau = _run(st, np.full(6, M * G), des, af, t)
    sign = des[np.arange(6), np.arange(6) % 3]
    axis = np.arange(6) % 3
    rate = sign * tq[axis] / j[axis] * t
    spun = st.omega_flu_rps[np.arange(6), axis]
    assert spun == pytest.approx(rate, rel=1e-9)
    others = st.omega_flu_rps.copy()
    others[np.arange(6), axis] = 0.0
    assert others == pytest.approx(np.zeros((6, 3)), abs=1e-15)
    assert st.euler_rad[np.arange(6), axis] == pytest.approx(0.5 * rate * t, rel=1e-6)
    assert tau[np.arange(6), axis] == pytest.approx(sign * tq[axis])


@pytest.mark.parametrize("law", ["px4", "ardupilot"])
def test_an_autopilot_vehicle_settles_on_the_desired_roll_pitch_and_yaw(law):
    """The px4 / ardupilot loops are given the setpoint's own attitude (ZYX roll, pitch,
    yaw): after 3 s roll and pitch are there within 5 mrad (the yaw, slower by MC_YAW_WEIGHT
    and ATC_ACCEL_Y_MAX, is still turning toward its 0.3 rad)."""
    from swarmctl.config import AirframeCfg
    cfg = AirframeCfg.model_validate("px4-sih" if law == "px4" else "arducopter-sitl")
    af = dynamics.AirframeParams(
        mass_kg=np.array([cfg.mass_kg]), inertia_kgm2=np.array([cfg.inertia_kgm2]),
        drag_nspm=np.array([cfg.drag_nspm]), att_kp=np.array([cfg.att_kp]),
        att_kd=np.array([cfg.att_kd]), att_law=law, torque_max_nm=np.array([cfg.torque_max_nm]),
        inner_gains=(cfg.inner_gains(),))
    des = np.array([[0.05, -0.1, 0.3]])
    st = dynamics.initial_state([[0, 0, 100.0]], hover_thrust_n=cfg.mass_kg * G)
    st, _ = dynamics.step_rigid_body_n(st, [cfg.mass_kg * G], des, af, 0.002, 1500)
    assert st.euler_rad[0, :2] == pytest.approx(des[0, :2], abs=5e-3)
    assert 0.2 < st.euler_rad[0, 2] < 0.4


def test_motor_lag_is_first_order_and_the_climb_integrates_it():
    """thrust' = (T_cmd - T) / tau: a step from m g to 2 m g reaches 2 m g - m g exp(-t /
    tau); the vertical speed is g (t - tau (1 - exp(-t / tau))) (no drag)."""
    tau = 0.05
    af = _airframe(1, drag_nspm=np.zeros((1, 3)), thrust_tau_s=np.array([tau]))
    st = dynamics.initial_state([[0, 0, 10.0]], hover_thrust_n=M * G)
    t = 0.1
    st, _ = _run(st, [2 * M * G], [[0, 0, 0]], af, t)
    assert st.thrust_n[0] == pytest.approx(2 * M * G - M * G * np.exp(-t / tau), rel=1e-9)
    assert st.v_enu_mps[0, 2] == pytest.approx(G * (t - tau * (1 - np.exp(-t / tau))), rel=1e-8)


def test_exactly_the_weight_on_the_ground_rests():
    """On the ground a thrust of exactly m g does not lift the vehicle: it rests (on_ground),
    level, at rest, also when it stays exactly at the ground's height (level setpoint)."""
    af = _airframe(1, ground_z_m=0.0)
    for des in ([0.1, 0, 0], [0, 0, 0]):
        st = dynamics.initial_state([[0, 0, 0.0]])
        st, _ = _run(st, [M * G], [des], af, 0.01)
        assert st.on_ground[0] and st.p_enu_m[0, 2] == 0.0 and not st.v_enu_mps.any()


def test_touchdown_is_inelastic_and_a_landed_vehicle_keeps_its_heading():
    """Hitting the ground at 2 m/s with thrust above the weight: z = ground and v_z = 0 at
    contact (no bounce), airborne again next. Settling below the weight, tilted and yawed
    0.7 rad: it rests level on its skids at heading 0.7."""
    af = _airframe(1, ground_z_m=0.0, drag_nspm=np.zeros((1, 3)))
    st = dynamics.initial_state([[0, 0, 0.001]], v_enu_mps=[[0, 0, -2.0]], hover_thrust_n=M * G)
    st, _ = dynamics.step_rigid_body(st, [1.1 * M * G], [[0, 0, 0]], af, DT)
    assert st.p_enu_m[0, 2] == 0.0 and st.v_enu_mps[0, 2] == 0.0 and not st.on_ground[0]
    e0 = np.array([0.3, -0.2, 0.7])
    st = dynamics.initial_state([[0, 0, 0.3]])
    st = dynamics.RigidBodyState(st.p_enu_m, st.v_enu_mps, rot_to_quat(euler_zyx_to_rot(e0))[None],
                                 st.omega_flu_rps, np.array([0.5 * M * G]), st.on_ground)
    st, _ = _run(st, [0.5 * M * G], [e0], af, 1.0)
    assert st.on_ground[0]
    assert st.euler_rad[0] == pytest.approx([0, 0, 0.7], abs=1e-6)
    # a ground at 2 m: it rests at 2 m
    st = dynamics.initial_state([[0, 0, 2.5]])
    st, _ = _run(st, [0.5 * M * G], [[0, 0, 0]], _airframe(1, ground_z_m=2.0), 1.0)
    assert st.on_ground[0] and st.p_enu_m[0, 2] == 2.0


def test_integer_inputs_are_integrated_as_floats():
    """Positions, velocities and thrusts given as integers (a YAML start, a literal) are
    physical quantities, not counts: 0.1 s at 1 m/s moves 0.1 m (not truncated to 0); a
    thrust set by with_thrust keeps its fractions."""
    af = _airframe(1, drag_nspm=np.zeros((1, 3)))
    p, v = dynamics.step_point_mass([[0, 0, 10]], [[1, 0, -2]], [[0, 0, 0]], af, 0.1)
    assert p[0] == pytest.approx([0.1, 0, 9.8]) and v.tolist() == [[1.0, 0.0, -2.0]]
    p, v = dynamics.step_point_mass([[0, 0, 10]], [[0, 0, 0]], [[1, 0, 0]], af, 0.1)
    assert v[0, 0] == pytest.approx(0.1 / M) and p[0, 0] == pytest.approx(0.5 * 0.01 / M)
    st = dynamics.with_thrust(dynamics.initial_state([[0, 0, 0]]), [2])
    st.thrust_n[0] += 0.5
    assert st.thrust_n.tolist() == [2.5]
    # a state of integer arrays (spinning at 1 rad/s, climbing on twice the weight) is the
    # same state as its float copy
    arrays = (np.array([[0, 0, 10]]), np.array([[1, 0, 0]]), np.array([[1, 0, 0, 0]]),
              np.array([[1, 0, 0]]), np.array([5]), np.zeros(1, bool))
    ints = dynamics.RigidBodyState(*arrays)
    floats = dynamics.RigidBodyState(*(a.astype(float) for a in arrays[:5]), arrays[5])
    out, _ = dynamics.step_rigid_body(ints, [2 * M * G], [[0, 0, 0]], af, 0.01)
    ref, _ = dynamics.step_rigid_body(floats, [2 * M * G], [[0, 0, 0]], af, 0.01)
    for f in ("p_enu_m", "v_enu_mps", "q_enu_flu", "omega_flu_rps", "thrust_n"):
        assert getattr(out, f) == pytest.approx(getattr(ref, f), abs=1e-15), f
    assert out.p_enu_m[0, 0] == pytest.approx(0.01) and out.v_enu_mps[0, 2] > 0.09
    assert 0.0 < out.q_enu_flu[0, 1] < 0.01 and out.omega_flu_rps[0, 0] < 1.0


@pytest.mark.parametrize("euler", [(-3.0, np.pi / 2, -1.7), (-3.0, -np.pi / 2, -2.7)])
def test_kernel_euler_at_gimbal_lock_is_plus_minus_90_deg(euler):
    """Pitch +-90 deg: sin(pitch) = -R20 rounds to 1 + 2e-16 for these attitudes; the
    pitch is +-pi/2, not NaN (and the state's start arrays are floats for integer input)."""
    q = dynamics.euler_to_quat(*euler)
    r20 = 2 * (q[1] * q[3] - q[0] * q[2]) / (q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    assert abs(r20) > 1.0                                # the rounding the clip absorbs
    got = dynamics._quat_to_euler(*q)
    assert np.isfinite(got).all() and got[1] == pytest.approx(euler[1], abs=1e-7)
    st = dynamics.initial_state([[0, 0, 10]], v_enu_mps=[[1, 0, 0]])
    st.p_enu_m[0, 2] += 0.5
    st.v_enu_mps[0, 0] += 0.25
    assert st.p_enu_m.tolist() == [[0, 0, 10.5]] and st.v_enu_mps.tolist() == [[1.25, 0, 0]]


def test_each_step_renormalises_the_attitude_quaternion():
    """A start quaternion of norm 1.01 (the same attitude) comes out of one step unit and
    still that attitude (no rates, no torque: level flight at rest)."""
    q = rot_to_quat(euler_zyx_to_rot(np.array([0.2, -0.3, 0.4])))[None]
    st = dynamics.initial_state([[0, 0, 50.0]], hover_thrust_n=M * G)
    st = dynamics.RigidBodyState(st.p_enu_m, st.v_enu_mps, 1.01 * q, st.omega_flu_rps,
                                 st.thrust_n, st.on_ground)
    out, _ = dynamics.step_rigid_body(st, [M * G], [[0.2, -0.3, 0.4]], _airframe(1), DT)
    assert np.linalg.norm(out.q_enu_flu) == pytest.approx(1.0, abs=1e-12)
    assert out.q_enu_flu == pytest.approx(q, abs=1e-9)
