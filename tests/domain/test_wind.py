"""Wind (swarmctl/domain/wind.py): ArduPilot's SIM_WIND_* semantics, the exact discrete
Gauss-Markov gust step, the air drag and the ``--wind`` option, each with worked numbers."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from swarmctl.domain.wind import (WindField, WindParams, air_drag_nspm, gust_sigma_mps, gust_step,
                                  mean_wind_enu_mps, parse_wind, wind_force_enu_n,
                                  wind_params_of)


def test_mean_wind_from_the_north_east_blows_south_west():
    """FROM 45 deg at 10 m/s: w = -10 (sin 45, cos 45, 0) = (-7.07, -7.07, 0); FROM 90 (east)
    blows toward -E."""
    assert np.allclose(mean_wind_enu_mps(WindParams(10.0, 45.0)), [-5 * 2 ** 0.5] * 2 + [0.0])
    assert np.allclose(mean_wind_enu_mps(WindParams(3.0, 90.0)), [-3.0, 0.0, 0.0], atol=1e-12)


def test_gust_sigma_splits_turb_over_the_horizontal_axes():
    """E|g_h|^2 = TURB^2: each horizontal axis TURB / sqrt 2; vertical TURB."""
    assert np.allclose(gust_sigma_mps(WindParams(turbulence_mps=2.0)), [2 ** 0.5, 2 ** 0.5, 2.0])


def test_gust_step_is_the_exact_first_order_discretisation():
    """a = exp(-dt/tau): dt = tau ln 2 gives a = 1/2, sqrt(1 - a^2) = sqrt(3)/2; with TURB = 2
    (sigma = (sqrt 2, sqrt 2, 2)), g = (1, -2, 4), n = (1, 0, -1):
    g' = (0.5 + sqrt(6)/2, -1, 2 - sqrt 3)."""
    p = WindParams(turbulence_mps=2.0, tau_s=0.3)
    g = gust_step([[1.0, -2.0, 4.0]], [[1.0, 0.0, -1.0]], 0.3 * math.log(2.0), p)
    assert np.allclose(g, [[0.5 + math.sqrt(6) / 2, -1.0, 2.0 - math.sqrt(3)]])
    # a long step forgets the gust: only the fresh draw times sigma is left
    assert np.allclose(gust_step([[5.0, 5.0, 5.0]], [[1.0, 1.0, 1.0]], 100.0, p),
                       [[2 ** 0.5, 2 ** 0.5, 2.0]])


def test_air_drag_is_the_models_drag_or_m_g_over_v_t():
    """Without V_t the air drag is drag_nspm (a copy); with it m g / V_t on every axis, per
    vehicle: 1.5 kg at 15 m/s is 0.981 N s/m, 3 kg at 30 m/s too, 0.5 kg at 10 m/s 0.4905."""
    whole = air_drag_nspm([1, 2], [[1, 1, 1], [2, 2, 2]])      # whole numbers: still floats
    assert whole.dtype == float and whole.tolist() == [[1.0] * 3, [2.0] * 3]
    d = np.array([[0.01, 0.02, 0.03], [0.1, 0.1, 0.1]])
    out = air_drag_nspm([1.0, 2.0], d)
    assert np.array_equal(out, d) and out is not d
    out[0, 0] = 9.0
    assert d[0, 0] == 0.01
    got = air_drag_nspm([1.5, 3.0, 0.5], np.zeros((3, 3)), [15.0, 30.0, 10.0])
    assert np.allclose(got, [[0.981] * 3, [0.981] * 3, [0.4905] * 3])
    got[0, 0] = 7.0                                   # writable, its own array
    assert got[1, 0] == pytest.approx(0.981)


def test_wind_force_replaces_the_models_drag_by_the_air_relative_one():
    """F = -D_air (v - w) + D v: v = (2, 0, -1), w = (5, 1, 0), D_air = 0.5, D = 0.1:
    (-0.5 * -3 + 0.2, -0.5 * -1, -0.5 * -1 - 0.1) = (1.7, 0.5, 0.4)."""
    f = wind_force_enu_n([[2.0, 0.0, -1.0]], [[5.0, 1.0, 0.0]], [[0.5] * 3], [[0.1] * 3])
    assert np.allclose(f, [[1.7, 0.5, 0.4]])


def test_a_calm_field_is_the_mean_wind_and_never_changes():
    """No turbulence: every vehicle sees the mean wind, step after step."""
    wf = WindField(WindParams(4.0, 270.0), 3)
    assert np.allclose(wf.w_enu_mps, [[4.0, 0.0, 0.0]] * 3)
    assert np.allclose(wf.step(0.1), [[4.0, 0.0, 0.0]] * 3) and np.all(wf.gust_enu_mps == 0)


@pytest.mark.parametrize("turb", [1.5, 0.5])
def test_each_vehicle_draws_its_own_seeded_stream_from_the_stationary_start(turb):
    """Vehicle k's gusts come from default_rng([seed, k]): it starts at sigma n_0 (the
    stationary distribution) and steps by the exact update with its next draw n_1; any
    turbulence above 0, below 1 m/s too."""
    p = WindParams(2.0, 0.0, turbulence_mps=turb, tau_s=0.2, seed=11)
    wf = WindField(p, 2)
    sigma = gust_sigma_mps(p)
    expected = []
    for k in range(2):
        r = np.random.default_rng([11, k])
        n0, n1 = r.standard_normal(3), r.standard_normal(3)
        assert np.allclose(wf.gust_enu_mps[k], sigma * n0)
        expected.append(mean_wind_enu_mps(p) + gust_step(sigma * n0, n1, 0.05, p))
    assert not np.allclose(wf.gust_enu_mps[0], wf.gust_enu_mps[1])
    w = wf.step(0.05)
    assert np.allclose(w, expected) and np.allclose(wf.w_enu_mps, w)


def test_wind_params_of_a_config_section():
    assert wind_params_of(None) is None
    cfg = SimpleNamespace(speed_mps=6.0, from_deg=180.0, turbulence_mps=1.0, tau_s=2.0, seed=5)
    assert wind_params_of(cfg) == WindParams(6.0, 180.0, 1.0, 2.0, 5)


def test_wind_option_reads_speed_direction_and_turbulence():
    """``SPEED,FROM_DEG[,TURB]``: spaces allowed, the direction taken modulo 360, TURB 0 when
    left out; the bounds [0, 60] and [0, 20] included."""
    assert parse_wind(" 8 , 270 ") == WindParams(8.0, 270.0, 0.0)
    assert parse_wind("5,-90,1") == WindParams(5.0, 270.0, 1.0)
    assert parse_wind("0,720") == WindParams(0.0, 0.0, 0.0)
    assert parse_wind("60,0,20") == WindParams(60.0, 0.0, 20.0)
    assert parse_wind("1,0,0") == WindParams(1.0, 0.0, 0.0)


@pytest.mark.parametrize("text, message", [
    ("8", "--wind '8': expected SPEED,FROM_DEG[,TURB]"),
    ("8,270,2,1", "--wind '8,270,2,1': expected SPEED,FROM_DEG[,TURB]"),
    ("x,270", "--wind 'x,270': SPEED 'x' is not a number"),
    ("8,west", "--wind '8,west': FROM_DEG 'west' is not a number"),
    ("8,270,hi", "--wind '8,270,hi': TURB 'hi' is not a number"),
    ("inf,0", "--wind 'inf,0': SPEED must be finite"),
    ("8,nan", "--wind '8,nan': FROM_DEG must be finite"),
    ("60.5,0", "--wind '60.5,0': SPEED must be in [0, 60] m/s"),
    ("-0.1,0", "--wind '-0.1,0': SPEED must be in [0, 60] m/s"),
    ("8,0,20.5", "--wind '8,0,20.5': TURB must be in [0, 20] m/s"),
    ("8,0,-0.5", "--wind '8,0,-0.5': TURB must be in [0, 20] m/s"),
])
def test_wind_option_refusals_name_the_part(text, message):
    with pytest.raises(ValueError) as exc:
        parse_wind(text)
    assert str(exc.value) == message
