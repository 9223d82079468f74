"""write_all(): every artefact exists; PNGs are valid; report.md carries the verdicts."""

from __future__ import annotations

import json
import struct
import zlib

import numpy as np

from swarmctl.report import Recording, load_npz, summarize, write_all
from swarmctl.report.figures import write_figures
from swarmctl.report.report_md import write_report

from .conftest import make_recording

PNG_SIG = b"\x89PNG\r\n\x1a\n"


def _assert_valid_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_SIG, path
    length, kind = struct.unpack(">I4s", data[8:16])
    assert kind == b"IHDR" and length == 13
    w, h = struct.unpack(">II", data[16:24])
    assert w > 200 and h > 200
    assert zlib.crc32(data[12:29]) == struct.unpack(">I", data[29:33])[0]  # IHDR CRC
    assert data.endswith(b"IEND\xaeB`\x82")
    assert len(data) > 5000  # not blank


def test_write_all_creates_every_file(tmp_path, obstacle_pass):
    out = tmp_path / "run"
    s = write_all(obstacle_pass, out)
    for name in ("summary.json", "timeseries.npz", "timeseries.csv", "report.md"):
        assert (out / name).stat().st_size > 0, name
    assert json.loads((out / "summary.json").read_text()) == s == summarize(obstacle_pass)
    assert load_npz(out / "timeseries.npz").equals(obstacle_pass)
    pngs = sorted((out / "figures").glob("*.png"))
    names = {p.stem for p in pngs}
    assert names == {"pair_distances", "velocity_errors", "obstacle_o1_distances", "obstacle_o2_distances",
                     "attitudes", "attitude_errors", "thrust", "torques", "lambda2", "trajectories"}
    for p in pngs:
        _assert_valid_png(p)
    md = (out / "report.md").read_text()
    for p in pngs:
        assert f"](figures/{p.name})" in md


def test_report_verdicts_tables_and_timeline(tmp_path, separating):
    s = write_all(separating, tmp_path, extra_sections=[("Bench notes", "seed 7, dt 0.1 s")])
    md = (tmp_path / "report.md").read_text()
    assert "## Theorem 1 invariants" in md and "FAIL" in md
    assert "1-2 @ 13.20 s" in md  # lost edge in the verdict row
    for section in ("## Connectivity", "## Pair distances", "## Saturation and final speed", "## Events timeline",
                    "## Bench notes"):
        assert section in md
    assert "## Obstacles" not in md  # no obstacles in this case
    # timeline rows are sorted by time and include recorded + derived events
    tl = md.split("## Events timeline")[1].split("##")[0]
    rows = [ln for ln in tl.splitlines() if ln.startswith("| ") and not ln.startswith("| t [s]")]
    times = [float(r.split("|")[1]) for r in rows]
    assert times == sorted(times)
    assert any("takeoff" in r for r in rows) and any("link degraded" in r and "alert" in r for r in rows)
    assert any("initial edge 1-2 lost" in r for r in rows)
    assert s["theorem1"]["all_passed"] is False


def test_report_passes_for_a_clean_static_formation(tmp_path):
    T = 50
    p = np.tile(np.array([[0, 0, 10], [20, 0, 10], [10, 17, 10]], float), (T, 1, 1))
    d13 = float(np.hypot(10, 17))                      # designed as flown: 20, 19.72, 19.72 m
    rec = make_recording(p, np.zeros_like(p), desired_m=np.array(
        [[0.0, 20.0, d13], [20.0, 0.0, d13], [d13, d13, 0.0]]))
    s = summarize(rec)
    assert s["theorem1"]["all_passed"] is True
    path = write_report(rec, s, [], tmp_path)
    assert "all objectives met" in path.read_text()


def test_figures_skip_absent_data_and_cap_large_n(tmp_path):
    """Point-mass run (NaN attitudes/torques/thrust) with N=60: no crash, attitude figures skipped."""
    T, N = 40, 60
    rng = np.random.default_rng(3)
    p = rng.uniform(-100, 100, (N, 3))[None] + np.zeros((T, 1, 1))
    base = make_recording(p, np.zeros_like(p), lambda2=np.ones(T), model="point-mass")
    nan3 = np.full((T, N, 3), np.nan)
    rec = Recording(**{**base.__dict__, "euler_rad": nan3, "euler_des_rad": nan3, "torque_nm": nan3,
                       "thrust_n": np.full((T, N), np.nan)})
    paths = write_figures(rec, tmp_path)
    assert {p.stem for p in paths} == {"pair_distances", "velocity_errors", "lambda2", "trajectories"}
    for p in paths:
        _assert_valid_png(p)


def test_degenerate_recordings_do_not_crash(tmp_path):
    """T=1 sample, N=1 vehicle, and non-sorted vehicle ids all produce a full report."""
    p1 = np.array([[[0.0, 0.0, 10.0]]])
    s = write_all(make_recording(p1, np.zeros_like(p1), lambda2=np.zeros(1)), tmp_path / "one")
    assert s["pairs"] == {} and s["sim_time_s"] == 0.0 and s["real_time_factor"] == 0.0
    assert (tmp_path / "one" / "report.md").exists()
    p = np.tile(np.array([[0, 0, 10], [20, 0, 10], [10, 17, 10]], float), (5, 1, 1))
    s = write_all(make_recording(p, np.zeros_like(p), ids=[7, 3, 5]), tmp_path / "ids")
    assert set(s["pairs"]) == {"3-5", "3-7", "5-7"}
    assert s["pairs"]["3-7"]["final_m"] == 20.0  # ids 7 (col 0) and 3 (col 1)
    assert set(s["connectivity"]["initial_edges"]) == {"3-5", "3-7", "5-7"}
