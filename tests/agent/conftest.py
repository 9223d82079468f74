"""The agent tests' shared pieces: the independent safety-layer reference of the control
tests (tests/control/safety_reference.py: barrier rows from their physics, the QP by
brute force), so that an agent's answer is checked against something other than the
kernel both of its paths call."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest


def _load_reference():
    path = Path(__file__).resolve().parents[1] / "control" / "safety_reference.py"
    spec = importlib.util.spec_from_file_location("safety_reference", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session")
def barrier_qp():
    """``barrier_qp(cfg, lookahead_s, p, v, u_nom)`` -> (u, active rows): vehicle 0's
    filtered u for one heard initial neighbour (row 1 of p, v) from the barrier rows
    written from physics (lookahead positions p + L v, alpha = brake_fraction of the
    envelope's omnidirectional acceleration, R_c = Delta - eps - margin, D_s = delta + eps
    + margin; rows 0 connectivity, 1 separation, then the envelope), by brute force."""
    ref = _load_reference()

    def solve(cfg, lookahead_s, p, v, u_nom):
        geo, sc, af = cfg.geometry, cfg.controller.safety, cfg.airframe
        m, g = af.mass_kg, ref.G
        t_min, t_max = af.thrust_min_mg * m * g, af.thrust_max_mg * m * g
        tilt = np.radians(af.tilt_max_deg)
        w = m * g
        omni = min(w * np.sin(tilt) * np.cos(np.pi / 12), t_max * np.cos(tilt) - w,
                   w - t_min) / m
        alpha = sc.brake_fraction * omni
        pa, po = p[0] + lookahead_s * v[0], p[1] + lookahead_s * v[1]
        rows = [ref.pair_row(pa, v[0], po, v[1], geo.comm_radius_m - geo.eps_m - sc.margin_m,
                             alpha, alpha, sc.gamma_ps, m, af.drag_nspm, True),
                ref.pair_row(pa, v[0], po, v[1], geo.min_separation_m + geo.eps_m + sc.margin_m,
                             alpha, alpha, sc.gamma_ps, m, af.drag_nspm, False)]
        return ref.closest_feasible(u_nom, rows + ref.envelope_rows(m, t_min, t_max, tilt))
    return solve
