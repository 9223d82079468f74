"""Recording: shape validation with field-named errors, exact npz round trip, CSV export."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from swarmctl.report import Recording, load_npz
from swarmctl.report.recording import write_timeseries_csv


def _kwargs(rec: Recording) -> dict:
    return {f.name: getattr(rec, f.name) for f in dataclasses.fields(rec)}


def test_arrays_are_coerced_to_numpy(separating):
    kw = _kwargs(separating)
    kw["t_s"] = kw["t_s"].tolist()
    kw["sat_tilt"] = kw["sat_tilt"].astype(int)
    rec = Recording(**kw)
    assert isinstance(rec.t_s, np.ndarray) and rec.t_s.dtype == float
    assert rec.sat_tilt.dtype == bool


@pytest.mark.parametrize("field,bad", [
    ("p_enu_m", lambda r: r.p_enu_m[:, :2]),  # N mismatch
    ("v_enu_mps", lambda r: r.v_enu_mps[:-1]),  # T mismatch
    ("obstacle_p_enu_m", lambda r: np.zeros((r.t_s.size, 1, 3))),  # M=2 expected
    ("euler_rad", lambda r: r.euler_rad[..., :2]),
    ("thrust_n", lambda r: r.thrust_n[:, :, None]),
    ("sat_thrust", lambda r: r.sat_thrust.T),
    ("lambda2", lambda r: r.lambda2[:-3]),
    ("desired_m", lambda r: np.zeros((3, 2))),
    ("torque_nm", lambda r: "not an array"),
])
def test_malformed_shape_raises_value_error_naming_field(obstacle_pass, field, bad):
    kw = _kwargs(obstacle_pass)
    kw[field] = bad(obstacle_pass)
    with pytest.raises(ValueError, match=rf"Recording\.{field}\b"):
        Recording(**kw)


@pytest.mark.parametrize("field,bad,match", [
    ("t_s", lambda r: r.t_s[::-1].copy(), "non-decreasing"),
    ("model", lambda r: "quadcopter", "not one of"),
    ("vehicle_ids", lambda r: [1, 1, 2], "duplicate"),
    ("initial_edges", lambda r: [(2, 2)], "distinct"),
    ("initial_edges", lambda r: [(1, 9)], "vehicle_ids"),
    ("initial_edges", lambda r: [(1, 2), (2, 1)], "duplicate"),
    ("events", lambda r: [{"t_s": 0.0}], "t_s, kind, text"),
    ("comm_radius_m", lambda r: "far", "expected a float"),
])
def test_malformed_metadata_raises(obstacle_pass, field, bad, match):
    kw = _kwargs(obstacle_pass)
    kw[field] = bad(obstacle_pass)
    with pytest.raises(ValueError, match=rf"Recording\.{field}.*{match}"):
        Recording(**kw)


def test_initial_edges_normalised_to_i_lt_j(obstacle_pass):
    kw = _kwargs(obstacle_pass)
    kw["initial_edges"] = [(3, 1), np.array([2, 1])]
    assert Recording(**kw).initial_edges == [(1, 3), (1, 2)]


def test_npz_round_trip_is_exact(tmp_path, separating, obstacle_pass):
    for rec in (separating, obstacle_pass):
        rec.lambda2[3] = np.nan  # NaN positions survive too
        path = rec.save_npz(tmp_path / f"{rec.case}.npz")
        back = load_npz(path)
        assert back.equals(rec)
        for f in dataclasses.fields(rec):
            a, b = getattr(rec, f.name), getattr(back, f.name)
            if isinstance(a, np.ndarray):
                assert a.dtype == b.dtype and a.shape == b.shape
                np.testing.assert_array_equal(a, b)
                assert a.tobytes() == b.tobytes()
            else:
                assert a == b, f.name
        assert back.initial_edges == rec.initial_edges and isinstance(back.initial_edges[0], tuple)


def test_npz_rejects_foreign_file(tmp_path):
    path = tmp_path / "x.npz"
    np.savez(path, _meta=np.array('{"schema": "other"}'))
    with pytest.raises(ValueError, match="swarmctl.recording/1"):
        load_npz(path)


def test_equals_detects_difference(separating):
    kw = _kwargs(separating)
    kw["p_enu_m"] = separating.p_enu_m.copy()
    kw["p_enu_m"][5, 1, 0] += 1e-12
    assert not Recording(**kw).equals(separating)


def test_csv_export(tmp_path, separating):
    path = write_timeseries_csv(separating, tmp_path / "ts.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert header[:4] == ["t_s", "p1_e_m", "p1_n_m", "p1_u_m"]
    assert header[-3:] == ["d_1-2_m", "d_1-3_m", "d_2-3_m"]
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (separating.t_s.size, 1 + 9 + 9 + 3)   # t, positions, velocities, pairs
    np.testing.assert_allclose(data[:, 0], separating.t_s)
    np.testing.assert_allclose(data[:, header.index("p2_e_m")], separating.p_enu_m[:, 1, 0], rtol=1e-8)
    np.testing.assert_allclose(data[:, header.index("v2_n_mps")], separating.v_enu_mps[:, 1, 1],
                               rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(data[:, header.index("d_1-2_m")], 10 + 3 * separating.t_s, rtol=1e-8)
