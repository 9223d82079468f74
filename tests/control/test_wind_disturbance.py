"""The wind model (swarmctl/domain/wind.py) and the disturbance observer
(swarmctl/control/disturbance.py): the physical facts they must reproduce."""
import math

import numpy as np
import pytest

from swarmctl.control.disturbance import (actuator_lag_step, clip_disturbance,
                                          disturbance_cap_mps2, heard_centroid, observer_step)
from swarmctl.domain.airframe import point_mass_rk4_1
from swarmctl.domain.wind import (WindField, WindParams, air_drag_nspm, mean_wind_enu_mps,
                                  parse_wind, wind_force_enu_n)


def test_wind_blows_from_the_direction_given():
    """SIM_WIND_DIR is where the wind comes FROM: 270 (west) blows toward +E."""
    assert np.allclose(mean_wind_enu_mps(WindParams(8.0, 270.0)), [8.0, 0.0, 0.0])
    assert np.allclose(mean_wind_enu_mps(WindParams(5.0, 0.0)), [0.0, -5.0, 0.0])


def test_mean_force_is_the_drag_on_the_air_relative_velocity():
    """At rest in a steady 8 m/s wind the force is D_air w; ArduPilot's multicopter drag
    m g / V_t (V_t = 15 m/s) makes that 2.62 N on 0.5 kg, 5.23 m/s^2."""
    d_air = air_drag_nspm([0.5], [[0.01, 0.01, 0.01]], [15.0])
    f = wind_force_enu_n(np.zeros((1, 3)), [[8.0, 0.0, 0.0]], d_air, [[0.01, 0.01, 0.01]])
    assert f[0] == pytest.approx([0.5 * 9.81 / 15 * 8, 0, 0])
    # moving with the air: no force beyond what the model's own drag already applies
    v = np.array([[8.0, 0.0, 0.0]])
    assert np.allclose(wind_force_enu_n(v, v, d_air, [[0.01] * 3]) - 0.01 * v, -0.01 * v * 0)


def test_gust_statistics_match_sim_wind_turb_and_the_correlation_time():
    """Stationary gusts: horizontal speed RMS = TURB, vertical std = TURB, mean 0, and the
    autocorrelation at lag tau is 1/e (first-order Gauss-Markov)."""
    p = WindParams(8.0, 270.0, 2.0, tau_s=0.5, seed=7)
    wf = WindField(p, 4)
    dt, steps = 0.02, 60000
    g = np.empty((steps, 4, 3))
    for k in range(steps):
        g[k] = wf.step(dt) - mean_wind_enu_mps(p)
    h_rms = math.sqrt(np.mean(g[..., 0] ** 2 + g[..., 1] ** 2))
    assert h_rms == pytest.approx(2.0, rel=0.05)
    assert g[..., 2].std() == pytest.approx(2.0, rel=0.05)
    assert np.abs(g.mean(axis=(0, 1))).max() < 0.1
    lag = int(round(p.tau_s / dt))
    x = g[:, :, 0]
    rho = np.mean(x[:-lag] * x[lag:]) / np.mean(x * x)
    assert rho == pytest.approx(math.exp(-1.0), abs=0.05)


def test_wind_is_seeded_and_deterministic():
    a, b = WindField(WindParams(3, 90, 1, seed=3), 2), WindField(WindParams(3, 90, 1, seed=3), 2)
    assert np.array_equal([a.step(0.02) for _ in range(50)], [b.step(0.02) for _ in range(50)])
    c = WindField(WindParams(3, 90, 1, seed=4), 2)
    assert not np.array_equal(a.step(0.02), c.step(0.02))


def test_wind_option_is_refused_naming_the_part():
    assert parse_wind("8,270,2") == WindParams(8.0, 270.0, 2.0)
    for bad, word in (("8", "SPEED,FROM_DEG"), ("x,270", "SPEED"), ("8,270,-1", "TURB"),
                      ("-3,0", "SPEED")):
        with pytest.raises(ValueError, match=word):
            parse_wind(bad)


def test_observer_recovers_a_constant_disturbance_of_a_point_mass():
    """(3) with an unknown constant force: the estimate converges to it within 1 %."""
    m, d, dt = 0.5, 0.01, 0.02
    f_true = np.array([2.6, -0.4, 0.3])
    cap = disturbance_cap_mps2([m], [0.05 * m * 9.81], [2 * m * 9.81], [math.radians(35)], 0.8)
    v = np.zeros(3)
    d_hat = np.full((1, 3), np.nan)
    u = np.array([0.3, 0.1, -0.2])
    for _ in range(200):
        v_prev = v.copy()
        for c in range(3):
            v[c] = point_mass_rk4_1(0.0, v[c], u[c] + f_true[c], m, d, dt)[1]
        d_hat = observer_step(d_hat, v_prev[None], v[None], u[None], [m], [[d] * 3], dt, 0.2, cap)
    assert np.allclose(d_hat[0] * m, f_true, rtol=0.01)


def test_observer_is_bounded_by_its_share_of_the_envelope():
    cap = disturbance_cap_mps2([0.5], [0.05 * 0.5 * 9.81], [2 * 0.5 * 9.81], [math.radians(35)], 0.8)
    assert cap[0] == pytest.approx([0.8 * 9.81 * math.tan(math.radians(35)), 0.8 * 9.81 * 0.95])
    big = clip_disturbance([[30.0, 40.0, -50.0]], cap)
    assert np.linalg.norm(big[0, :2]) == pytest.approx(cap[0, 0])
    assert big[0, 2] == pytest.approx(-cap[0, 1])


def test_actuator_lag_mean_force_is_exact_for_a_held_command():
    mean, end = actuator_lag_step(np.zeros((1, 3)), np.ones((1, 3)), 0.02, 0.1)
    assert end[0, 0] == pytest.approx(1 - math.exp(-0.2))
    assert mean[0, 0] == pytest.approx(1 - 0.1 / 0.02 * (1 - math.exp(-0.2)))


def test_anchor_centroid_only_from_the_whole_swarm():
    rows = np.array([[0.0, 0, 0], [3.0, 0, 0]])
    assert np.all(np.isnan(heard_centroid(rows, 3)))
    assert np.allclose(heard_centroid(rows, 2), [[1.5, 0, 0]] * 2)


def test_the_agents_one_vehicle_observer_step_is_the_array_form():
    """disturbance_step1 (the agent's step, in place) gives the numbers of
    actuator_lag_step + observer_step + clip_disturbance, from no estimate and from one,
    inside the cap and beyond it."""
    import numpy as np
    from swarmctl.control.disturbance import (actuator_lag_step, disturbance_step1,
                                              observer_step)
    rng = np.random.default_rng(3)
    mass, drag = 0.5, np.array([0.01, 0.02, 0.03])
    cap = np.array([[2.0, 1.5]])
    d, um = np.full(3, np.nan), np.full(3, np.nan)
    d_ref, um_ref = d.copy()[None], um.copy()[None]
    for k in range(40):
        v0, v1 = rng.normal(size=3), rng.normal(size=3)
        u = rng.normal(size=3) * (5.0 if k % 7 == 0 else 0.5)
        mean, um_ref = actuator_lag_step(um_ref, u[None], 0.02, 0.12)
        d_ref = observer_step(d_ref, v0[None], v1[None], mean, np.array([mass]), drag[None],
                              0.02, 0.5, cap)
        disturbance_step1(d, um, v0, v1, u, mass, drag, 0.02, 0.12, 0.5, 2.0, 1.5)
        assert np.allclose(d, d_ref[0], atol=1e-12) and np.allclose(um, um_ref[0], atol=1e-12)
