"""The `Recording` of one flight (simulated or real), per docs/contracts.md.

Both ``swarmctl sim`` and ``swarmctl run`` produce a :class:`Recording`; every
report artefact (summary.json, figures reproducing the paper's Figs 6-21,
report.md) is a pure function of it.

Shapes (T samples, N vehicles, M obstacles)::

    t_s (T,)  p_enu_m / v_enu_mps (T,N,3)  obstacle_p_enu_m (T,M,3)
    euler_rad / euler_des_rad (T,N,3)  thrust_n (T,N)  torque_nm (T,N,3)
    u_n (T,N,3)  sat_thrust / sat_tilt (T,N) bool  lambda2 (T,)
    desired_m (N,N)
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

NPZ_SCHEMA = "swarmctl.recording/1"

# name -> (shape spec, dtype kind); letters are resolved from t_s / vehicle_ids / obstacle_ids
_ARRAY_SPECS: dict[str, tuple[tuple[str | int, ...], type]] = {
    "t_s": (("T",), float),
    "p_enu_m": (("T", "N", 3), float),
    "v_enu_mps": (("T", "N", 3), float),
    "obstacle_p_enu_m": (("T", "M", 3), float),
    "euler_rad": (("T", "N", 3), float),
    "euler_des_rad": (("T", "N", 3), float),
    "thrust_n": (("T", "N"), float),
    "torque_nm": (("T", "N", 3), float),
    "u_n": (("T", "N", 3), float),
    "sat_thrust": (("T", "N"), bool),
    "sat_tilt": (("T", "N"), bool),
    "lambda2": (("T",), float),
    "desired_m": (("N", "N"), float),
}
_SCALARS = ("comm_radius_m", "min_separation_m", "obstacle_min_separation_m", "eps_m", "wall_time_s")
MODELS = ("point-mass", "6dof", "mavlink")


@dataclass(eq=False)
class Recording:
    """Time series of one run; see docs/contracts.md. Arrays are numpy (coerced and
    shape-checked in ``__post_init__``; a mismatch raises ``ValueError`` naming the field)."""

    case: str
    model: str  # "point-mass" | "6dof" | "mavlink"
    vehicle_ids: list[int]
    obstacle_ids: list[str]
    t_s: np.ndarray
    p_enu_m: np.ndarray
    v_enu_mps: np.ndarray
    obstacle_p_enu_m: np.ndarray
    euler_rad: np.ndarray  # roll, pitch, yaw of R_enu_flu (ZYX)
    euler_des_rad: np.ndarray
    thrust_n: np.ndarray
    torque_nm: np.ndarray
    u_n: np.ndarray
    sat_thrust: np.ndarray
    sat_tilt: np.ndarray
    lambda2: np.ndarray  # algebraic connectivity of the graph used
    comm_radius_m: float  # Delta of (6)
    min_separation_m: float  # delta_ij of (6)
    obstacle_min_separation_m: float  # delta^o_ik of (7)
    eps_m: float  # epsilon of (6)/(7)
    desired_m: np.ndarray  # d_ij at the end of the run
    initial_edges: list[tuple[int, int]]  # vehicle ids, i<j
    wall_time_s: float
    events: list[dict] = field(default_factory=list)  # {"t_s", "kind", "text"}
    home_z_m: list[float] | None = None   # (N,) each vehicle's home (ground) in the swarm frame
    min_height_m: float | None = None     # the safety layer's floor above home
    max_height_m: float | None = None     # its ceiling above home (None: none)
    # the virtual leader r(t) at each sample (T,3) (None: no reference, the paper's law);
    # reference_level: plane horizontal, r_z is every vehicle's commanded altitude
    reference_p_enu_m: np.ndarray | None = None
    reference_level: bool = False
    # mixed fleets: (N,) each vehicle's Delta_i; a pair's link limit is
    # Delta_ij = min(Delta_i, Delta_j) (None: comm_radius_m for every pair)
    comm_radii_m: list[float] | None = None

    # ------------------------------------------------------------------ validation
    def __post_init__(self) -> None:
        self.case = str(self.case)
        self.model = str(self.model)
        if self.model not in MODELS:
            raise ValueError(f"Recording.model: {self.model!r} is not one of {MODELS}")
        self.vehicle_ids = [int(v) for v in self.vehicle_ids]
        self.obstacle_ids = [str(o) for o in self.obstacle_ids]
        if len(set(self.vehicle_ids)) != len(self.vehicle_ids):
            raise ValueError(f"Recording.vehicle_ids: duplicate ids in {self.vehicle_ids}")
        if len(set(self.obstacle_ids)) != len(self.obstacle_ids):
            raise ValueError(f"Recording.obstacle_ids: duplicate ids in {self.obstacle_ids}")
        if not self.vehicle_ids:
            raise ValueError("Recording.vehicle_ids: at least one vehicle is required")
        for name, (_, kind) in _ARRAY_SPECS.items():
            try:
                arr = np.asarray(getattr(self, name), dtype=kind)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"Recording.{name}: cannot convert to a {kind.__name__} array: {exc}") from exc
            setattr(self, name, arr)
        t = self.t_s
        if t.ndim != 1 or t.size < 1:
            raise ValueError(f"Recording.t_s: expected shape (T,) with T >= 1, got {t.shape}")
        dims = {"T": t.shape[0], "N": len(self.vehicle_ids), "M": len(self.obstacle_ids)}
        for name, (spec, _) in _ARRAY_SPECS.items():
            want = tuple(dims[s] if isinstance(s, str) else s for s in spec)
            got = getattr(self, name).shape
            if got != want:
                sym = "(" + ",".join(str(s) for s in spec) + ")"
                raise ValueError(
                    f"Recording.{name}: expected shape {sym} = {want} "
                    f"(T={dims['T']}, N={dims['N']}, M={dims['M']}), got {got}"
                )
        if not np.all(np.isfinite(t)):
            raise ValueError("Recording.t_s: contains non-finite times")
        if t.size > 1 and np.any(np.diff(t) < 0):
            raise ValueError("Recording.t_s: times must be non-decreasing")
        for name in _SCALARS:
            try:
                setattr(self, name, float(getattr(self, name)))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"Recording.{name}: expected a float, got {getattr(self, name)!r}") from exc
        ids = set(self.vehicle_ids)
        edges = []
        for e in self.initial_edges:
            try:
                i, j = (int(x) for x in e)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"Recording.initial_edges: {e!r} is not a pair of vehicle ids") from exc
            if i == j or i not in ids or j not in ids:
                raise ValueError(f"Recording.initial_edges: {e!r} must be two distinct ids from vehicle_ids")
            edges.append((min(i, j), max(i, j)))  # normalised to i < j (contract order)
        if len(set(edges)) != len(edges):
            raise ValueError("Recording.initial_edges: duplicate edges")
        self.initial_edges = edges
        evs = []
        for ev in self.events:
            if not isinstance(ev, dict) or not {"t_s", "kind", "text"} <= set(ev):
                raise ValueError(f"Recording.events: {ev!r} must be a dict with keys t_s, kind, text")
            evs.append(dict(ev))
        self.events = evs
        if self.home_z_m is not None:
            self.home_z_m = [float(z) for z in self.home_z_m]
            if len(self.home_z_m) != len(self.vehicle_ids):
                raise ValueError(f"Recording.home_z_m: expected {len(self.vehicle_ids)} values, "
                                 f"got {len(self.home_z_m)}")
        if self.min_height_m is not None:
            self.min_height_m = float(self.min_height_m)
        if self.max_height_m is not None:
            self.max_height_m = float(self.max_height_m)
        if self.reference_p_enu_m is not None:
            ref = np.asarray(self.reference_p_enu_m, dtype=float)
            if ref.shape != (t.shape[0], 3):
                raise ValueError(f"Recording.reference_p_enu_m: expected shape (T,3) = "
                                 f"({t.shape[0]}, 3), got {ref.shape}")
            self.reference_p_enu_m = ref
        self.reference_level = bool(self.reference_level)
        if self.comm_radii_m is not None:
            self.comm_radii_m = [float(r) for r in self.comm_radii_m]
            if len(self.comm_radii_m) != len(self.vehicle_ids) or not all(
                    np.isfinite(r) and r > 0 for r in self.comm_radii_m):
                raise ValueError(f"Recording.comm_radii_m: expected {len(self.vehicle_ids)} positive "
                                 f"finite values, got {self.comm_radii_m}")

    # ------------------------------------------------------------------ helpers
    @property
    def n_vehicles(self) -> int:
        return len(self.vehicle_ids)

    @property
    def n_obstacles(self) -> int:
        return len(self.obstacle_ids)

    def pair_comm_m(self, ii, jj) -> np.ndarray:
        """Delta_ij = min(Delta_i, Delta_j) of the pairs (column indices); comm_radius_m for
        every pair unless the fleet is mixed."""
        ii = np.asarray(ii, np.intp)
        if self.comm_radii_m is None:
            return np.full(ii.shape, self.comm_radius_m)
        r = np.asarray(self.comm_radii_m)
        return np.minimum(r[ii], r[np.asarray(jj, np.intp)])

    def index_of(self, vehicle_id: int) -> int:
        """Column index of ``vehicle_id`` in the (.., N, ..) arrays."""
        return self.vehicle_ids.index(int(vehicle_id))

    def equals(self, other: "Recording") -> bool:
        """Exact equality (arrays bitwise incl. NaN positions, metadata, events)."""
        if not isinstance(other, Recording):
            return False
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray):
                if a.dtype != b.dtype or a.shape != b.shape or not np.array_equal(a, b, equal_nan=a.dtype.kind == "f"):
                    return False
            elif a != b:
                return False
        return True

    # ------------------------------------------------------------------ npz I/O
    def save_npz(self, path: str | Path) -> Path:
        """Write every field to a compressed ``.npz`` (no pickles; metadata as JSON)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {
            "schema": NPZ_SCHEMA,
            "case": self.case,
            "model": self.model,
            "vehicle_ids": self.vehicle_ids,
            "obstacle_ids": self.obstacle_ids,
            "initial_edges": [list(e) for e in self.initial_edges],
            "events": self.events,
            "home_z_m": self.home_z_m,
            "min_height_m": self.min_height_m,
            "max_height_m": self.max_height_m,
            "reference_level": self.reference_level,
            "comm_radii_m": self.comm_radii_m,
            **{k: getattr(self, k) for k in _SCALARS},
        }
        arrays = {name: getattr(self, name) for name in _ARRAY_SPECS}
        if self.reference_p_enu_m is not None:
            arrays["reference_p_enu_m"] = self.reference_p_enu_m
        with open(path, "wb") as fh:
            np.savez_compressed(fh, _meta=np.array(json.dumps(meta, default=_json_default)), **arrays)
        return path

    @classmethod
    def load_npz(cls, path: str | Path) -> "Recording":
        """Inverse of :meth:`save_npz` (exact round trip)."""
        with np.load(Path(path), allow_pickle=False) as z:
            meta = json.loads(str(z["_meta"]))
            if meta.get("schema") != NPZ_SCHEMA:
                raise ValueError(f"{path}: not a {NPZ_SCHEMA} file (schema={meta.get('schema')!r})")
            arrays = {name: z[name] for name in _ARRAY_SPECS}
            if "reference_p_enu_m" in z.files:
                arrays["reference_p_enu_m"] = z["reference_p_enu_m"]
        meta.pop("schema")
        meta["initial_edges"] = [tuple(e) for e in meta["initial_edges"]]
        return cls(**meta, **arrays)


def save_npz(rec: Recording, path: str | Path) -> Path:
    """Functional alias of :meth:`Recording.save_npz`."""
    return rec.save_npz(path)


def load_npz(path: str | Path) -> Recording:
    """Functional alias of :meth:`Recording.load_npz`."""
    return Recording.load_npz(path)


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


# ---------------------------------------------------------------------- geometry
def pair_indices(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Column indices (i, j), i<j, of all N(N-1)/2 vehicle pairs."""
    return np.triu_indices(n, k=1)


def edge_indices(rec: Recording, edges: list[tuple[int, int]] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Column indices of the given vehicle-id pairs (default: ``rec.initial_edges``)."""
    edges = rec.initial_edges if edges is None else edges
    pos = {v: k for k, v in enumerate(rec.vehicle_ids)}
    ii = np.array([pos[i] for i, _ in edges], dtype=np.intp)
    jj = np.array([pos[j] for _, j in edges], dtype=np.intp)
    return ii, jj


def pair_distances_m(p_enu_m: np.ndarray, ii: np.ndarray, jj: np.ndarray) -> np.ndarray:
    """||p_i - p_j|| of (6) for the listed pairs: (T,N,3) -> (T,P), vectorised."""
    return np.linalg.norm(p_enu_m[:, ii, :] - p_enu_m[:, jj, :], axis=-1)


def obstacle_distances_m(rec: Recording) -> np.ndarray:
    """||p_i - p^o_k|| of (7): (T,M,N)."""
    return np.linalg.norm(rec.p_enu_m[:, None, :, :] - rec.obstacle_p_enu_m[:, :, None, :], axis=-1)


def pair_scope(rec: Recording, max_all_pairs_n: int = 50) -> tuple[str, list[tuple[int, int]]]:
    """Pairs reported in summaries / CSV: all i<j pairs when N <= 50, else the initial edges."""
    ids = rec.vehicle_ids
    if rec.n_vehicles <= max_all_pairs_n:
        ii, jj = pair_indices(rec.n_vehicles)
        pairs = [tuple(sorted((ids[a], ids[b]))) for a, b in zip(ii, jj)]
        return "all", sorted(pairs)
    return "initial_edges", list(rec.initial_edges)


def pair_key(i: int, j: int) -> str:
    return f"{i}-{j}"


# ---------------------------------------------------------------------- CSV export
def write_timeseries_csv(rec: Recording, path: str | Path, max_all_pairs_n: int = 50) -> Path:
    """CSV of the main time series: t_s; per vehicle its ENU position ``p<id>_{e,n,u}_m``,
    velocity ``v<id>_{e,n,u}_mps`` and, where the homes are known, height above home
    ``h<id>_above_home_m``; pair distances ``d_<i>-<j>_m``.

    Pair columns follow :func:`pair_scope` (all pairs for N <= 50, else initial edges)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _, pairs = pair_scope(rec, max_all_pairs_n)
    ii, jj = edge_indices(rec, pairs)
    T = rec.t_s.shape[0]
    cols, parts = ["t_s"], [rec.t_s[:, None]]
    cols += [f"p{v}_{ax}_m" for v in rec.vehicle_ids for ax in ("e", "n", "u")]
    parts.append(rec.p_enu_m.reshape(T, -1))
    cols += [f"v{v}_{ax}_mps" for v in rec.vehicle_ids for ax in ("e", "n", "u")]
    parts.append(rec.v_enu_mps.reshape(T, -1))
    if rec.home_z_m is not None:
        cols += [f"h{v}_above_home_m" for v in rec.vehicle_ids]
        parts.append(rec.p_enu_m[:, :, 2] - np.asarray(rec.home_z_m)[None, :])
    cols += [f"d_{pair_key(i, j)}_m" for i, j in pairs]
    parts.append(pair_distances_m(rec.p_enu_m, ii, jj))
    np.savetxt(path, np.concatenate(parts, axis=1), delimiter=",", header=",".join(cols),
               comments="", fmt="%.9g")
    return path
