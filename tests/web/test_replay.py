"""Replay of a finished run: the snapshot at a time is the recorded sample at or before
it, the playback clock obeys the page's controls, a bad OUT is one line (exit 2)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from swarmctl.cli.main import main
from swarmctl.report.recording import Recording
from swarmctl.web.replay import Replay, ReplayError


class _Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def _write_run(out, T=11, comm_radii_m=None):
    """Three vehicles; vehicle 2 moves east at 1 m/s from 10 m beside vehicle 1 (t = 0..10 s,
    1 Hz); vehicle 3 stays 30 m north of 1 (Delta = 25: never linked to 1)."""
    t = np.arange(T, dtype=float)
    p = np.zeros((T, 3, 3))
    p[:, 1, 0] = 10.0 + t
    p[:, 2, 1] = 30.0
    z3 = np.zeros((T, 3, 3))
    rec = Recording(
        case="unit", model="mavlink", vehicle_ids=[1, 2, 3], obstacle_ids=["o1"], t_s=t,
        p_enu_m=p, v_enu_mps=np.broadcast_to([[0, 0, 0], [1, 0, 0], [0, 0, 0]], (T, 3, 3)),
        obstacle_p_enu_m=np.broadcast_to([[0.0, -8.0, 0.0]], (T, 1, 3)),
        euler_rad=z3, euler_des_rad=z3, thrust_n=np.zeros((T, 3)), torque_nm=z3, u_n=z3,
        sat_thrust=np.zeros((T, 3), bool), sat_tilt=np.zeros((T, 3), bool),
        lambda2=np.full(T, 0.5), comm_radius_m=25.0, min_separation_m=2.0,
        obstacle_min_separation_m=4.0, eps_m=0.5, desired_m=np.full((3, 3), 12.0),
        initial_edges=[(1, 2)], wall_time_s=1.0, comm_radii_m=comm_radii_m)
    out.mkdir(parents=True, exist_ok=True)
    rec.save_npz(out / "timeseries.npz")
    (out / "summary.json").write_text(json.dumps({"case": "unit"}))
    (out / "events.jsonl").write_text(
        '{"t_s": 2.0, "kind": "alert", "text": "a"}\n{"t_s": 7.5, "kind": "run", "text": "b"}\n'
        '{"t_s": 9.0, "kind": "run", "te')     # a killed run's torn last line
    return rec


def test_snapshot_at_is_the_recorded_sample_at_or_before(tmp_path):
    """At t = 4.6 s the page shows the 4 s sample: pair 1-2 at 14 m (a link, margin
    (25 - 14)/25 = 0.44; 2-3 at sqrt(14^2+30^2) = 33.1 m is beyond Delta), the obstacle 8 m
    from vehicle 1 (margin (8 - 4)/4 = 1), targets 12 m, the events up to 4.6 s; the torn
    line of events.jsonl is dropped and counted."""
    _write_run(tmp_path)
    r = Replay(tmp_path, playing=False)
    s = r.snapshot_at(4.6)
    assert s["t_s"] == 4.0 and s["replay"]["sample"] == 4
    assert [(e["a"], e["b"]) for e in s["links"]] == [(1, 2)]
    assert s["links"][0]["d_m"] == pytest.approx(14.0) and s["links"][0]["margin"] == pytest.approx(0.44)
    assert s["links"][0]["initial"]
    assert s["health"]["min_pair"]["m"] == pytest.approx(14.0)
    assert s["health"]["min_obstacle"] == {"m": 8.0, "pair": [1, "o1"], "margin": 1.0}
    assert {(d["a"], d["b"], d["d_m"]) for d in s["targets"]["desired_m"]} == \
        {(1, 2, 12.0), (1, 3, 12.0), (2, 3, 12.0)}
    assert [e["text"] for e in s["events"]] == ["a"]
    assert r.bad_event_lines == 1
    h = r.history()
    assert h["t_s"] == list(np.arange(11.0)) and h["lambda2"][0] == 0.5
    assert h["pair"][4] == pytest.approx((14.0 - 2.0) / 2.0)
    assert h["link"][4] == pytest.approx((25.0 - 14.0) / 25.0)


def test_a_mixed_fleets_replay_judges_links_against_Delta_ij(tmp_path):
    """Vehicle 2's radio reaches 20 m (the others' 25): pair 1-2 at 14 m has the margin
    (20 - 14)/20 = 0.3, not 0.44, on the map and in the link history; at 10 s (20 m) it is
    no link of (6)."""
    _write_run(tmp_path, comm_radii_m=[25.0, 20.0, 25.0])
    r = Replay(tmp_path, playing=False)
    s = r.snapshot_at(4.0)
    assert s["links"][0]["margin"] == pytest.approx(0.3)
    assert r.snapshot_at(10.0)["links"] == []
    assert r.history()["link"][4] == pytest.approx((20.0 - 14.0) / 20.0)


def test_playback_clock_follows_the_controls(tmp_path):
    """Playing at 2x advances 2 s of run per wall second; pause holds; seek clamps to the
    run; play at the end starts over; bad values are ValueErrors (the server's 400)."""
    _write_run(tmp_path)
    clock = _Clock()
    r = Replay(tmp_path, speed=2.0, clock=clock)
    clock.t += 1.5
    assert r.snapshot()["t_s"] == 3.0
    r.control({"playing": False})
    clock.t += 5.0
    assert r.now_s() == pytest.approx(3.0)
    assert r.control({"seek_s": 99})["t_s"] == 10.0
    assert r.control({"seek_s": -5})["t_s"] == 0.0
    r.control({"seek_s": 10.0})
    assert r.control({"playing": True})["t_s"] == 0.0
    clock.t += 100
    assert r.now_s() == 10.0 and not r.playing            # stops at the end
    for bad in ({"seek_s": "x"}, {"seek_s": float("nan")}, {"speed": 0}, {"playing": 1},
                {"jump": 1}):
        with pytest.raises(ValueError):
            r.control(bad)


def test_bad_out_dir_is_one_line_exit_2(tmp_path, capsys):
    """No directory, no recording, a file that is no recording: one `swarmctl: error:` line."""
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "timeseries.npz").write_bytes(b"not a zip")
    for out in (tmp_path / "missing", tmp_path, tmp_path / "junk"):
        assert main(["replay", str(out), "--http", "127.0.0.1:0"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("swarmctl: error: "), err
    with pytest.raises(ReplayError, match="not an .npz"):
        Replay(tmp_path / "junk")
    _write_run(tmp_path / "ok")
    assert main(["replay", str(tmp_path / "ok"), "--http", "127.0.0.1:x"]) == 2
    assert main(["replay", str(tmp_path / "ok"), "--speed", "-1"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 2


def test_run_http_bad_value_is_one_line_exit_2(tmp_path, capsys):
    """`swarmctl run --http` with no port is refused before anything starts."""
    cfg = Path(__file__).resolve().parents[2] / "configs" / "paper-6dof.yaml"
    assert main(["run", str(cfg), "--out", str(tmp_path / "x"),
                 "--http", "localhost"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["swarmctl: error: --http 'localhost': expected HOST:PORT, e.g. 127.0.0.1:8080"]
    assert not (tmp_path / "x").exists()
