"""The report of a mixed fleet: Theorem 1's connectivity row judges each initial edge
against its own Delta_ij - eps (Delta_ij = min(Delta_i, Delta_j)), and the per-vehicle
radii survive the npz round trip."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from swarmctl.report import Recording
from swarmctl.report.report_md import render_report
from swarmctl.report.summary import summarize

from .conftest import DT_S, EPS_M, make_recording


def _three(spread_m: float):
    """1-2 grows from 30 m to 30 + spread, 1-3 stays at 30 m; vehicle 2 has a 40 m radio."""
    t = np.arange(0, 10.0, DT_S)
    T = t.size
    p = np.zeros((T, 3, 3))
    p[:, 1, 0] = 30.0 + spread_m * t / t[-1]
    p[:, 2, 1] = 30.0
    rec = make_recording(p, np.zeros_like(p), t=t, initial_edges=[(1, 2), (1, 3)])
    return dataclasses.replace(rec, comm_radii_m=[50.0, 40.0, 50.0])


def test_edge_is_lost_at_its_own_delta(tmp_path):
    """1-2 reaches 45 m: beyond its Delta_12 - eps = 39.5 m (lost), still inside the fleet's
    50 m - eps (with the one Delta it would pass)."""
    rec = _three(15.0)
    s = summarize(rec)
    lost = s["connectivity"]["lost_edges"]
    assert [e["pair"] for e in lost] == ["1-2"]
    assert lost[0]["distance_m"] >= 40.0 - EPS_M
    assert not s["theorem1"]["1_no_initial_edge_lost"]
    assert s["connectivity"]["lost_at_m_by_edge"] == {"1-2": 39.5, "1-3": 49.5}
    assert s["params"]["comm_radius_by_vehicle"] == {"1": 50.0, "2": 40.0, "3": 50.0}
    scalar = summarize(dataclasses.replace(rec, comm_radii_m=None))
    assert scalar["connectivity"]["lost_edges"] == []
    md = render_report(s, [], tmp_path)
    assert "Δ_ij − ε = 39.5…49.5 m" in md and "50 (Δ_i: 2: 40)" in md


def test_comm_radii_round_trip_and_are_validated(tmp_path):
    rec = _three(5.0)
    back = Recording.load_npz(rec.save_npz(tmp_path / "r.npz"))
    assert back.comm_radii_m == [50.0, 40.0, 50.0] and back.equals(rec)
    with pytest.raises(ValueError, match="comm_radii_m"):
        dataclasses.replace(rec, comm_radii_m=[50.0, float("nan"), 50.0])
    with pytest.raises(ValueError, match="comm_radii_m"):
        dataclasses.replace(rec, comm_radii_m=[50.0, 40.0])
