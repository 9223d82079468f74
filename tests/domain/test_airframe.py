"""The point-mass model (3) of swarmctl/domain/airframe.py: one RK4 step along one axis,
against the closed-form solution of m p'' = -D p' + u with u held."""
import math

import numpy as np
import pytest

from swarmctl.domain.airframe import AirframeParams, point_mass_rk4_1


def _exact(p, v, u, m, d, t):
    """m v' = u - d v: v(t) = v_inf + (v - v_inf) e^(-k t), k = d/m, v_inf = u/d;
    p(t) = p + v_inf t + (v - v_inf)(1 - e^(-k t)) / k."""
    k, vinf = d / m, u / d
    e = math.exp(-k * t)
    return p + vinf * t + (v - vinf) * (1.0 - e) / k, vinf + (v - vinf) * e


@pytest.mark.parametrize("p, v, u, m, d, dt", [
    (0.0, 1.0, 3.0, 2.0, 0.5, 0.1),
    (-4.0, -2.0, 0.5, 0.5, 0.01, 0.02),
    (10.0, 3.0, -6.0, 1.5, 2.0, 0.3),
])
def test_one_rk4_step_follows_the_drag_solution(p, v, u, m, d, dt):
    """RK4 is exact to fourth order: its local error, with k = D/m and dv = v - u/D, is
    |dv| (k dt)^5 / 120 in v and |dv| dt (k dt)^4 / 120 in p (held within twice that, plus rounding); a
    wrong coefficient errs already at second order, |dv| k dt^2."""
    pn, vn = point_mass_rk4_1(p, v, u, m, d, dt)
    pe, ve = _exact(p, v, u, m, d, dt)
    k, dv = d / m, abs(v - u / d)
    assert vn == pytest.approx(ve, rel=0, abs=dv * (k * dt) ** 5 / 60 + 1e-12)
    assert pn == pytest.approx(pe, rel=0, abs=dv * dt * (k * dt) ** 4 / 60 + 1e-12)


def test_without_drag_the_step_is_exact_constant_acceleration():
    """D = 0: p' = v + (u/m) t, so p(dt) = p + v dt + u dt^2 / (2m), v(dt) = v + u dt / m:
    from (1, 2) with u = 4 N on 2 kg over 0.5 s, (2.25, 3)."""
    pn, vn = point_mass_rk4_1(1.0, 2.0, 4.0, 2.0, 0.0, 0.5)
    assert pn == pytest.approx(2.25, abs=1e-12) and vn == pytest.approx(3.0, abs=1e-12)


def test_at_terminal_velocity_nothing_changes_but_the_position():
    """u = D v: no acceleration, p advances by v dt."""
    pn, vn = point_mass_rk4_1(5.0, 4.0, 2.0, 1.0, 0.5, 0.25)
    assert pn == pytest.approx(6.0, abs=1e-12) and vn == pytest.approx(4.0, abs=1e-12)


def test_airframe_params_count_their_vehicles():
    """``n`` is the number of vehicles, the length of ``mass_kg``."""
    af = AirframeParams(mass_kg=np.array([0.5, 0.7, 1.0]), inertia_kgm2=np.ones((3, 3)),
                        drag_nspm=np.ones((3, 3)), att_kp=np.ones(3), att_kd=np.ones(3))
    assert af.n == 3 and isinstance(af.n, int)
    assert AirframeParams([1.0], [[1, 1, 1]], [[0, 0, 0]], [2.0], [3.5]).n == 1
