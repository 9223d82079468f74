"""Formation shapes -> slot offsets and d_ij (swarmctl/control/shapes.py, formation.shape)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from swarmctl import config
from swarmctl.control.shapes import ShapeError, desired_from_offsets, slot_offsets

ROOT = Path(__file__).resolve().parents[2]


def _d(c, a, b):
    return float(np.linalg.norm(c[a] - c[b]))


def test_ring_of_four_is_a_square_and_of_six_a_hexagon_of_radius_spacing():
    """A regular n-gon with side s: n = 4 has diagonals s sqrt(2); n = 6 has its vertices s from
    the centre (circumradius s / (2 sin(pi/6)) = s); the centroid is the origin."""
    sq = slot_offsets("ring", 4, 10.0)
    assert _d(sq, 0, 1) == pytest.approx(10.0) and _d(sq, 0, 2) == pytest.approx(10.0 * math.sqrt(2))
    hexa = slot_offsets("ring", 6, 7.0)
    assert np.linalg.norm(hexa, axis=1) == pytest.approx(np.full(6, 7.0))
    assert np.abs(hexa.mean(axis=0)).max() < 1e-12


def test_line_grid_and_wedge_distances():
    """line: k s apart; grid of 5: 3 columns (ceil sqrt 5), rows s apart, diagonal s sqrt 2;
    wedge: apex to each first slot s, the two first slots 2 s sin 45 deg = s sqrt 2 apart."""
    ln = slot_offsets("line", 3, 7.0)
    assert _d(ln, 0, 2) == pytest.approx(14.0)
    g = slot_offsets("grid", 5, 10.0)
    assert _d(g, 0, 2) == pytest.approx(20.0)        # same row, two columns apart
    assert _d(g, 0, 3) == pytest.approx(10.0)        # slot 3 starts the second row
    assert _d(g, 1, 3) == pytest.approx(10.0 * math.sqrt(2))
    w = slot_offsets("wedge", 5, 10.0)
    assert _d(w, 0, 1) == pytest.approx(10.0) and _d(w, 0, 2) == pytest.approx(10.0)
    assert _d(w, 1, 2) == pytest.approx(10.0 * math.sqrt(2))
    assert _d(w, 0, 3) == pytest.approx(20.0)


def test_heading_turns_the_layout_without_changing_distances():
    """Turning by the heading is a rotation about the centroid: every d_ij stays."""
    a = slot_offsets("wedge", 7, 12.0)
    b = slot_offsets("wedge", 7, 12.0, heading_rad=math.radians(30))
    i, j = np.triu_indices(7, 1)
    assert np.linalg.norm(a[i] - a[j], axis=1) == pytest.approx(np.linalg.norm(b[i] - b[j], axis=1))
    assert not np.allclose(a, b)


def test_pairs_beyond_delta_get_delta_and_bad_shapes_are_refused():
    """d_ij is the slot distance, capped at Delta for pairs the shape puts beyond it."""
    c = slot_offsets("line", 4, 30.0)
    d = desired_from_offsets(c, np.array([0, 0, 0]), np.array([1, 2, 3]), 50.0)
    assert d == pytest.approx([30.0, 50.0, 50.0])
    with pytest.raises(ShapeError):
        slot_offsets("star", 4, 10.0)
    with pytest.raises(ShapeError):
        slot_offsets("custom", 3, points_enu_m=[[0, 0, 0], [1, 0, 0]])


def test_ring10_config_turns_the_shape_into_d_ij():
    """configs/ring10.yaml: ring of 10 with side 22 m; second neighbours 2 * 22 cos 18 deg =
    41.85 m apart (initial edges too), third neighbours 22 sin 54 / sin 18 = 57.6 m, beyond
    Delta = 50 m: d_ij = 50 (repulsion only)."""
    cfg = config.load(ROOT / "configs" / "ring10.yaml")
    d = cfg.desired_pair_m(np.array([0, 0, 0, 0]), np.array([1, 2, 3, 9]))
    assert d == pytest.approx([22.0, 2 * 22 * math.cos(math.radians(18)), 50.0, 22.0], abs=1e-9)


def _tree(**formation):
    return {"geometry": {"comm_radius_m": 50.0, "min_separation_m": 5.0,
                         "obstacle_min_separation_m": 5.0, "obstacle_active_m": 15.0},
            "formation": formation,
            "vehicles": [{"id": k + 1, "start_enu_m": [30.0 * k, 0.0, 0.0]} for k in range(3)]}


def test_config_refuses_shapes_it_could_not_hold():
    """A shape edge that is not an initial edge cannot attract; a spacing inside the
    safety layer's separation bound is refused (Assumption 2 under the layer); a custom
    shape needs one point per vehicle."""
    ok = config.from_tree(_tree(shape={"type": "line", "spacing_m": 30.0}))
    assert ok.formation.desired_m == 30.0
    with pytest.raises(config.ConfigError, match="not linked at the start"):
        config.from_tree(_tree(shape={"type": "ring", "spacing_m": 30.0}))   # 1-3 at 30 m, start 60
    with pytest.raises(config.ConfigError, match="must be >"):
        config.from_tree(_tree(shape={"type": "line", "spacing_m": 5.2}))
    with pytest.raises(config.ConfigError, match="3 vehicles|one per vehicle"):
        config.from_tree(_tree(shape={"type": "custom", "points_enu_m": [[0, 0, 0], [30, 0, 0]]}))
    with pytest.raises(config.ConfigError, match="spacing_m"):
        config.from_tree(_tree(shape={"type": "grid"}))


def test_mixed_airframes_that_would_be_flown_as_one_are_refused():
    """Per-vehicle airframes: the attitude law is one per swarm and motor lag / torque
    limits are all-or-nothing in the model, so a mixture is refused instead of silently
    flying one vehicle's value for all; differing masses and thrust limits are fine."""
    tree = _tree(shape={"type": "line", "spacing_m": 30.0})
    tree["vehicles"][1]["airframe"] = {"mass_kg": 1.2, "thrust_max_mg": 2.5}
    cfg = config.from_tree(tree)
    assert cfg.airframe_of(cfg.vehicles[1]).mass_kg == 1.2
    tree["vehicles"][2]["airframe"] = {"att_law": "finite_time"}
    with pytest.raises(config.ConfigError, match="att_law"):
        config.from_tree(tree)
    tree["vehicles"][2]["airframe"] = {"motor_tau_s": 0.0}
    with pytest.raises(config.ConfigError, match="motor_tau_s"):
        config.from_tree(tree)
