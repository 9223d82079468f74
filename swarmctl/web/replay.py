"""A finished run on the live page: ``Replay(out_dir)`` turns ``OUT/timeseries.npz``
(``swarmctl.recording/1``), ``summary.json`` and ``events.jsonl`` into the same
``swarmctl.live/1`` snapshots a live monitor pushes, on a playback clock the page's
slider drives (play, pause, seek, speed).

What a recording does not hold is shown as unknown: who heard whom (links are the
pairs in the band of (6), as the recording's lambda2 counts them), autopilot modes,
link ages, hover estimates; obstacles are points (the recording keeps their centres,
as the report's obstacle distances do).
"""
from __future__ import annotations

import json
import math
import time
import zipfile
from pathlib import Path

import numpy as np

from ..monitor import Limits, ObstacleSample, VehicleSample
from ..report.recording import Recording
from .snapshot import live_snapshot

HISTORY_POINTS = 1500        # the time plots' resolution over the whole run
EVENTS_SHOWN = 8


class ReplayError(ValueError):
    """OUT is not a finished run (one line, names the file)."""


class Replay:
    def __init__(self, out_dir: str | Path, speed: float = 1.0, playing: bool = True,
                 clock=time.monotonic):
        self.out = Path(out_dir)
        if not self.out.is_dir():
            raise ReplayError(f"{self.out}: no such run directory")
        npz = self.out / "timeseries.npz"
        if not npz.is_file():
            raise ReplayError(f"{npz}: missing (not the output of swarmctl run / sim?)")
        if not zipfile.is_zipfile(npz):
            raise ReplayError(f"{npz}: not an .npz recording (not a zip archive)")
        try:
            self.rec = Recording.load_npz(npz)
        except Exception as exc:   # a truncated zip, a foreign npz, a bad field: one line
            raise ReplayError(f"{npz}: cannot read the recording: "
                              f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
                              ) from None
        self.summary = self._summary()
        self.events, self.bad_event_lines = self._events()
        rec = self.rec
        mixed = rec.comm_radii_m is not None and any(
            r != rec.comm_radius_m for r in rec.comm_radii_m)
        self.limits = Limits(rec.min_separation_m, rec.comm_radius_m,
                             rec.obstacle_min_separation_m, rec.eps_m, rec.comm_radius_m,
                             frozenset(rec.initial_edges), min_height_m=rec.min_height_m,
                             vehicle_comm_m=tuple(zip(rec.vehicle_ids, rec.comm_radii_m))
                             if mixed else ())
        self.t_start_s, self.t_end_s = float(rec.t_s[0]), float(rec.t_s[-1])
        self.clock = clock
        self.speed = _speed(speed)
        self.playing = bool(playing)
        self.t_s = self.t_start_s
        self._wall = clock()
        self._history = None
        self._obs_v = _finite_diff(rec.t_s, rec.obstacle_p_enu_m)

    # ------------------------------------------------------------ playback
    def now_s(self) -> float:
        """Run time shown now (advances with the wall clock while playing)."""
        w = self.clock()
        if self.playing:
            self.t_s += (w - self._wall) * self.speed
            if self.t_s >= self.t_end_s:
                self.t_s, self.playing = self.t_end_s, False
        self._wall = w
        return self.t_s

    def control(self, req: dict) -> dict:
        """The page's POST /api/control: ``{"seek_s": t}``, ``{"playing": bool}``,
        ``{"speed": x}`` (any of them); ValueError on a bad value (a 400)."""
        self.now_s()
        unknown = set(req) - {"seek_s", "playing", "speed"}
        if unknown:
            raise ValueError(f"unknown control {sorted(unknown)}")
        if "seek_s" in req:
            t = req["seek_s"]
            if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
                raise ValueError("seek_s must be a finite number")
            self.t_s = min(max(float(t), self.t_start_s), self.t_end_s)
        if "speed" in req:
            self.speed = _speed(req["speed"])
        if "playing" in req:
            if not isinstance(req["playing"], bool):
                raise ValueError("playing must be true or false")
            self.playing = req["playing"]
            if self.playing and self.t_s >= self.t_end_s:
                self.t_s = self.t_start_s      # play at the end: from the start again
        return self.state()

    def state(self) -> dict:
        return {"t_start_s": self.t_start_s, "t_end_s": self.t_end_s,
                "playing": self.playing, "speed": self.speed, "t_s": round(self.t_s, 3)}

    # ------------------------------------------------------------ snapshots
    def snapshot(self) -> dict:
        """The page's view at the playback time (the sample at or before it)."""
        t = self.now_s()
        return self.snapshot_at(t)

    def snapshot_at(self, t_s: float) -> dict:
        rec = self.rec
        k = int(np.clip(np.searchsorted(rec.t_s, t_s, side="right") - 1, 0, len(rec.t_s) - 1))
        p, v = rec.p_enu_m[k], rec.v_enu_mps[k]
        yaw = rec.euler_rad[k, :, 2]
        home = rec.home_z_m
        vehicles = [VehicleSample(vid, tuple(p[n]), tuple(v[n]), None,
                                  height_above_home_m=None if home is None
                                  else float(p[n, 2] - home[n]))
                    for n, vid in enumerate(rec.vehicle_ids)]
        obstacles = [ObstacleSample(oid, tuple(rec.obstacle_p_enu_m[k, m]),
                                    tuple(self._obs_v[k, m]))
                     for m, oid in enumerate(rec.obstacle_ids)]
        details = {vid: {"yaw_enu_rad": float(yaw[n]), "phase": "replay"}
                   for n, vid in enumerate(rec.vehicle_ids)}
        snap = live_snapshot(t_s=float(rec.t_s[k]), vehicles=vehicles, limits=self.limits,
                             obstacles=obstacles, details=details, desired_m=rec.desired_m,
                             swarm=f"{rec.case} / {rec.model}", source="replay")
        snap["replay"] = {**self.state(), "sample": k}
        shown = [e for e in self.events if e.get("t_s", math.inf) <= t_s + 1e-9]
        snap["events"] = shown[-EVENTS_SHOWN:]
        return snap

    def history(self) -> dict:
        """The time plots' series over the whole run (at most HISTORY_POINTS samples):
        lambda2 as recorded, and the health line's relative margins per sample."""
        if self._history is None:
            self._history = _history(self.rec, self.limits)
        return self._history

    # ------------------------------------------------------------ files
    def _summary(self) -> dict | None:
        f = self.out / "summary.json"
        if not f.is_file():
            return None
        try:
            s = json.loads(f.read_text())
        except (ValueError, OSError) as exc:
            raise ReplayError(f"{f}: not JSON ({exc})") from None
        return s if isinstance(s, dict) else None

    def _events(self) -> tuple[list[dict], int]:
        f = self.out / "events.jsonl"
        if not f.is_file():
            return [dict(e) for e in self.rec.events], 0
        out, bad = [], 0
        for line in f.read_text(errors="replace").splitlines():
            try:
                e = json.loads(line)
                if not isinstance(e, dict) or not isinstance(e.get("t_s"), (int, float)):
                    raise ValueError
            except ValueError:
                bad += 1       # a torn last line of a killed run, garbage: dropped, counted
                continue
            out.append({"t_s": float(e["t_s"]), "kind": str(e.get("kind", "")),
                        "text": str(e.get("text", ""))})
        out.sort(key=lambda e: e["t_s"])
        return out, bad


def _speed(x) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not (0 < x <= 1000):
        raise ValueError("speed must be a number in (0, 1000]")
    return float(x)


def _finite_diff(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Velocities of the recorded obstacle centres (the recording keeps positions only)."""
    if p.shape[0] < 2 or p.shape[1] == 0:
        return np.zeros_like(p)
    return np.gradient(p, t, axis=0) if np.all(np.diff(t) > 0) else np.zeros_like(p)


def _history(rec: Recording, lim: Limits, chunk: int = 64) -> dict:
    T, n = rec.t_s.shape[0], rec.n_vehicles
    idx = np.unique(np.linspace(0, T - 1, min(T, HISTORY_POINTS)).round().astype(int))
    p = rec.p_enu_m[idx]
    i, j = np.triu_indices(n, k=1)
    pair = np.full(len(idx), np.nan)
    if len(i):
        for a in range(0, len(idx), chunk):
            d = np.linalg.norm(p[a:a + chunk, i] - p[a:a + chunk, j], axis=-1)
            pair[a:a + chunk] = (d.min(axis=1) - lim.delta_m) / lim.delta_m
    obst = np.full(len(idx), np.nan)
    if rec.n_obstacles:
        d = np.linalg.norm(p[:, None] - rec.obstacle_p_enu_m[idx][:, :, None], axis=-1)
        obst = (d.min(axis=(1, 2)) - lim.delta_o_m) / lim.delta_o_m
    link = np.full(len(idx), np.nan)
    if rec.initial_edges:
        pos = {v: k for k, v in enumerate(rec.vehicle_ids)}
        ei = np.array([pos[a] for a, _ in rec.initial_edges])
        ej = np.array([pos[b] for _, b in rec.initial_edges])
        d = np.linalg.norm(p[:, ei] - p[:, ej], axis=-1)
        comm = lim.pair_comm_m([a for a, _ in rec.initial_edges],
                               [b for _, b in rec.initial_edges])      # Delta_ij per edge
        link = ((comm - d) / comm).min(axis=1)

    def col(x, nd):
        return [None if not math.isfinite(v) else round(float(v), nd) for v in x]
    return {"t_s": col(rec.t_s[idx], 3), "lambda2": col(rec.lambda2[idx], 6),
            "pair": col(pair, 4), "obstacle": col(obst, 4), "link": col(link, 4)}


__all__ = ["Replay", "ReplayError"]
