"""The altitude band's potential P^B (swarmctl/control/band.py, docs/paper-mapping.md item
34): zero inside the band shrunk by its inset, C1, its gradient bounded by k_B sat, and in
the moving-frame law it enters v_hat and u as the slot term does."""
import numpy as np
import pytest

from swarmctl.control.band import AltitudeBand, band_gradient, band_potential, outside_band

BAND = AltitudeBand(25.0, 35.0, gain_n_per_m=0.3, sat_m=3.0)
HOME = -30.0


def test_the_inset_is_five_percent_of_the_width_at_most_a_metre():
    assert BAND.inner_m == pytest.approx((25.5, 34.5))
    assert AltitudeBand(10.0, 110.0).inner_m == pytest.approx((11.0, 109.0))


@pytest.mark.parametrize("height", [20.0, 25.2, 25.5, 30.0, 34.5, 34.9, 36.0, 45.0])
def test_the_gradient_is_the_potentials_and_points_back_into_the_band(height):
    z = np.array([HOME + height])
    g = band_gradient(z, HOME, BAND)
    eps = 1e-6
    num = (band_potential(z + eps, HOME, BAND) - band_potential(z - eps, HOME, BAND)) / (2 * eps)
    assert g[0, :2].tolist() == [0.0, 0.0]
    assert g[0, 2] == pytest.approx(num, abs=1e-6)
    lo, hi = BAND.inner_m
    assert np.sign(g[0, 2]) == (1.0 if height > hi else -1.0 if height < lo else 0.0)
    assert abs(g[0, 2]) <= BAND.gain_n_per_m * BAND.sat_m + 1e-12
    assert outside_band(height, BAND) == (not lo <= height <= hi)


def test_each_row_is_measured_from_its_own_home_and_an_unknown_home_pulls_nothing():
    z = np.zeros(3)                  # 30 m above the first home, 20 m above the second
    g = band_gradient(z, np.array([-30.0, -20.0, np.nan]), BAND)
    assert g[0, 2] == 0.0 and g[2, 2] == 0.0
    assert g[1, 2] == pytest.approx(-0.3 * 3.0)     # 5.5 m below: saturated, pushed up


def test_in_the_law_the_band_changes_nothing_inside_and_enters_like_the_slot_term_outside():
    """moving_frame_step with a band: a formation inside its inner band gets exactly the
    paper's u and filter input; one vehicle above it gets -grad P^B in its filter input
    h_slot (v_hat of (9) with P^B in P) and a downward u at rest on d_ij, where the paper's
    law gives zero: -grad P^B plus (12)'s response to the new sliding variable."""
    from swarmctl.control.position import ControlGains, Geometry
    from swarmctl.control.reference import MissionParams, moving_frame_step
    gains = ControlGains(potential_shape="c1", inner_band="hold_max", boundary_layer_mps=0.05)
    geom = Geometry(5.0, 50.0, 5.0, 15.0)
    tri = np.array([[0.0, 0.0, 0.0], [30.0, 0.0, 0.0], [15.0, 15.0 * np.sqrt(3), 0.0]])
    ref = (tri.mean(axis=0), np.zeros(3), np.zeros(3))

    def step(p, band, home):
        out, h_slot = moving_frame_step(
            p, np.zeros((3, 3)), None, None, np.zeros((0, 3)), np.zeros((0, 3)),
            np.array([0, 0, 1]), np.array([1, 2, 2]), np.full(3, 30.0), np.ones(3, bool),
            np.full((3, 3), 0.01), np.full(3, 0.5), 0.02, gains, geom, ref, None,
            MissionParams(band=band), home_z_m=home)
        return out.u_n, h_slot
    inside = tri + [0.0, 0.0, 1.0]                  # 31 m above a home at -30 m
    u0, h0 = step(inside, None, None)
    u1, h1 = step(inside, BAND, HOME)
    assert u1 == pytest.approx(u0, abs=1e-12) and h1 == pytest.approx(h0, abs=1e-12)
    high = tri + [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]
    high[2, 2] = 36.5 + HOME                      # 2 m above the inner band's 34.5 m
    u0, h0 = step(high, None, None)
    u1, h1 = step(high, BAND, HOME)
    pull = 0.3 * 2.0
    assert h1[2] - h0[2] == pytest.approx([0.0, 0.0, -pull], abs=1e-9)
    assert h1[:2] == pytest.approx(h0[:2], abs=1e-12)
    assert u1[2, :2] == pytest.approx(u0[2, :2], abs=1e-12)
    assert u1[2, 2] - u0[2, 2] < -pull


def test_the_potential_is_huber_of_the_error_summed_over_the_fleet():
    """P^B = k_B sum H(e): e = 2 m above the inner band gives k_B e^2/2 = 0.6; e = 5 m below
    (beyond sat = 3 m) gives k_B sat (|e| - sat/2) = 0.3 * 3 * 3.5 = 3.15; inside the band
    and with an unknown home, 0."""
    z = HOME + np.array([36.5, 20.5, 30.0, 30.0])
    home = np.array([HOME, HOME, HOME, np.nan])
    assert band_potential(z[:1], home[:1], BAND) == pytest.approx(0.6)
    assert band_potential(z[1:2], home[1:2], BAND) == pytest.approx(3.15)
    assert band_potential(z, home, BAND) == pytest.approx(0.6 + 3.15)
    assert band_potential(z[2:], home[2:], BAND) == 0.0


def test_the_error_and_gradient_at_the_inner_edges_and_beyond_the_saturation():
    """e = z - clip(z, lo', hi'): 0 on the edges 25.5 and 34.5 m; the gradient k_B e below
    sat and k_B sat beyond it, upward too (45 m: e = 10.5 m, pulled down at 0.9 N)."""
    from swarmctl.control.band import band_error_m
    heights = np.array([25.5, 34.5, 35.5, 24.5, 45.0])
    assert band_error_m(HOME + heights, HOME, BAND) == pytest.approx([0.0, 0.0, 1.0, -1.0, 10.5])
    g = band_gradient(HOME + heights, np.full(5, HOME), BAND)
    assert g[:, 2] == pytest.approx([0.0, 0.0, 0.3, -0.3, 0.9])
    assert not outside_band(25.5, BAND) and not outside_band(34.5, BAND)
    assert outside_band(float("nan"), BAND) and outside_band(25.49, BAND)
