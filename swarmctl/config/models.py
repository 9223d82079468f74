"""Scenario configuration: the pydantic models of every section (types, units, ranges).

Loaded and validated once at the edge. Every refusal names the file and the
field. Beyond types and units, a config must satisfy the paper's
Assumption 1 (the initial graph (6) is connected) and Assumption 2
(delta < d_ij < Delta for initial neighbours, d_ij > delta for all pairs).
"""
from __future__ import annotations

import math
from typing import Literal, Union

import numpy as np
from pydantic import Field, field_validator, model_validator

from ..control.position import ControlGains, Geometry
from .airframe import AirframeCfg
from .base import G_MPS2, ConfigError, Vec3, _finite, _Model  # noqa: F401  (re-exported)
from .comm import CommRadii
from .disturbance import DisturbanceCfg, WindCfg


class Origin(_Model):
    lat_deg: float = Field(47.397742, ge=-90, le=90)
    lon_deg: float = Field(8.545594, ge=-180, le=180)
    alt_m: float = Field(488.0, ge=-500, le=9000)


SWARM_NAME_MAX = 32            # the operator CLI checks --swarm against the same rule
SWARM_NAME_PATTERN = r"^[A-Za-z0-9_\-]{1,%d}$" % SWARM_NAME_MAX


class Swarm(_Model):
    name: str = Field("swarm", pattern=SWARM_NAME_PATTERN)
    origin: Origin = Origin()


class GeometryCfg(_Model):
    comm_radius_m: float = Field(gt=0)
    min_separation_m: float = Field(gt=0)
    obstacle_min_separation_m: float = Field(gt=0)
    obstacle_active_m: float = Field(gt=0)
    obstacle_detection_m: float | None = Field(None, gt=0)
    eps_m: float = Field(0.1, ge=0)

    @model_validator(mode="after")
    def _ordered(self):
        if not self.min_separation_m < self.comm_radius_m:
            raise ValueError("min_separation_m must be < comm_radius_m")
        if not self.obstacle_min_separation_m < self.obstacle_active_m:
            raise ValueError("obstacle_min_separation_m must be < obstacle_active_m")
        return self

    def to_geometry(self) -> Geometry:
        return Geometry(self.min_separation_m, self.comm_radius_m,
                        self.obstacle_min_separation_m, self.obstacle_active_m)


class SafetyCfg(_Model):
    """The safety layer between (12) and (27) (swarmctl/control/safety.py)."""

    mode: Literal["cbf", "paper"] = "cbf"        # paper: the law of (12) as printed, no layer
    gamma_ps: float = Field(1.0, gt=0, le=50)      # dh/dt >= -gamma h
    brake_fraction: float = Field(0.7, gt=0, le=1)  # of the envelope's omnidirectional acceleration
    margin_m: float = Field(0.3, ge=0, le=10)      # kept inside Delta - eps, delta + eps, delta_o + eps
    lookahead_s: float = Field(0.1, ge=0, le=1)    # barriers at p + v * lookahead


class ControllerCfg(_Model):
    alpha1: float = Field(1.0, gt=0)
    alpha2: float = Field(1.0, gt=0)
    alpha3: float = Field(0.1, ge=0)
    alpha4: float = Field(0.001, ge=0)
    beta_n: float = Field(0.1, ge=0)
    k_r: float = Field(1.0, gt=0)
    k_a: float = Field(4.0, gt=0)
    k_d: float = Field(0.5, gt=0)
    k_o: float = Field(1.0, gt=0)
    filter_lambda_s: float = Field(0.05, gt=0)
    # sgn(s) of (12) as s/phi inside |s| < phi (docs/paper-mapping.md item 20); 0: the sign
    boundary_layer_mps: float = Field(0.05, ge=0)
    # flight-safe defaults (docs/paper-mapping.md items 11, 12); configs/paper.yaml names
    # the printed forms explicitly
    potential_shape: Literal["printed", "c1"] = "c1"
    inner_band: Literal["printed", "hold_max"] = "hold_max"
    w_form: Literal["printed", "proof", "fade"] = "fade"   # printed: configs/paper.yaml
    sliding_reference: Literal["filtered", "raw"] = "filtered"
    connectivity_preservation: bool = True   # False: comparison potential (38)
    rate_hz: float = Field(50.0, gt=0, le=2000)
    safety: SafetyCfg = SafetyCfg()            # barrier layer between (12) and (27)
    yaw_enu_rad: float = 0.0
    # an agent engages at its current heading and turns to yaw_enu_rad at this rate
    yaw_rate_dps: float = Field(30.0, gt=0, le=720)
    saturate: bool = True
    # observer + centroid anchor (item 32); None: config.disturbance.observer_on
    disturbance_observer: bool | None = None
    disturbance: DisturbanceCfg = DisturbanceCfg()

    def to_gains(self, eps_m: float) -> ControlGains:
        names = ControlGains.__dataclass_fields__.keys()
        values = {k: getattr(self, k) for k in names if k != "eps_m" and k != "nu"}
        return ControlGains(eps_m=eps_m, **values)


MAX_SYSID = 250          # MAVLink system ids of vehicles (251-255: ground stations, tools)
MAX_VEHICLE_ID = 65535


class VehicleCfg(_Model):
    # the swarm id (bus, operator, ports); the MAVLink system id is ``mavlink_sysid``
    id: int = Field(ge=1, le=MAX_VEHICLE_ID)
    sysid: int | None = Field(None, ge=1, le=MAX_SYSID)
    start_enu_m: Vec3
    # where it stands before take-off, [E, N] (on the ground) or [E, N, U]; None: on the
    # ground below start_enu_m. Given for any vehicle, the take-off flies the join of
    # swarmctl/domain/takeoff.py
    home_enu_m: tuple[float, ...] | None = None

    @field_validator("home_enu_m")
    @classmethod
    def _home(cls, v):
        if v is not None and len(v) not in (2, 3):
            raise ValueError(f"give [E, N] or [E, N, U] (m), got {len(v)} numbers")
        return v

    velocity_enu_mps: Vec3 = (0.0, 0.0, 0.0)
    flavour: Literal["px4", "ardupilot"] = "px4"
    airframe: AirframeCfg | None = None
    mavlink: str | None = None
    # udpin links: the autopilot's HOST:PORT (default: the first autopilot that speaks)
    autopilot_addr: str | None = Field(None, pattern=r"^[A-Za-z0-9_.-]+:[0-9]{1,5}$")
    signing_key_file: str | None = None     # MAVLink 2 signing key (docs/security.md)
    # Delta_i of a mixed fleet (None: geometry.comm_radius_m); a pair links within
    # Delta_ij = min(Delta_i, Delta_j) (docs/paper-mapping.md, mixed fleets)
    comm_radius_m: float | None = Field(None, gt=0, le=1e5)
    _f = field_validator("start_enu_m", "velocity_enu_mps")(_finite)

    @property
    def mavlink_sysid(self) -> int:
        """The autopilot's MAVLink system id on its own link: ``sysid`` if given, else the
        id for ids up to 250, else ``(id - 1) % 250 + 1`` (ids 251-500 -> 1-250, as a
        second bridge process numbers its autopilots)."""
        if self.sysid is not None:
            return self.sysid
        return (self.id - 1) % MAX_SYSID + 1


class ConstantPath(_Model):
    type: Literal["constant"]
    start_enu_m: Vec3
    velocity_enu_mps: Vec3
    _f = field_validator("start_enu_m", "velocity_enu_mps")(_finite)


class RotatingPath(_Model):
    type: Literal["rotating"]
    start_enu_m: Vec3
    speed_mps: float = 2.0
    rate_rps: float = Field(0.01, gt=0)
    _f = field_validator("start_enu_m")(_finite)


class WaypointPath(_Model):
    type: Literal["waypoints"]
    points_enu_m: list[Vec3] = Field(min_length=1)
    speed_mps: float = Field(gt=0)
    loop: bool = False


class ObstacleCfg(_Model):
    id: str = Field(pattern=r"^[A-Za-z0-9_\-]{1,16}$")
    path: Union[ConstantPath, RotatingPath, WaypointPath] = Field(discriminator="type")
    radius_m: float = Field(0.0, ge=0)
    t_start_s: float = Field(0.0, ge=0)


class ShapeCfg(_Model):
    """A layout of slots (swarmctl/control/shapes.py): d_ij = slot distances."""

    type: Literal["line", "ring", "grid", "wedge", "custom"]
    spacing_m: float | None = Field(None, gt=0)
    heading_deg: float = 0.0                 # counter-clockwise from east
    points_enu_m: list[Vec3] | None = None   # custom: one slot per vehicle, in vehicle order

    @model_validator(mode="after")
    def _complete(self):
        if self.type == "custom":
            if not self.points_enu_m:
                raise ValueError("custom shape needs points_enu_m (one [x, y, z] per vehicle)")
        elif self.spacing_m is None:
            raise ValueError(f"shape {self.type} needs spacing_m")
        return self


class FormationCfg(_Model):
    """d_ij: one value for all pairs, optionally per pair ("1-2": 35), or from a shape.

    ``plane: horizontal`` holds every vehicle at ``altitude_m`` above the ground
    (a separate altitude law; the distance potentials act in the horizontal
    plane; docs/paper-mapping.md item 22). ``altitude_band_m`` [lo, hi]: heights above
    each vehicle's home the formation flies between, any shape (item 34): a 3-D
    formation is pulled back into it after an avoidance; routes and gotos must keep
    the formation's centroid inside it."""

    desired_m: float | None = Field(None, gt=0)
    pairs: dict[str, float] = {}
    shape: ShapeCfg | None = None
    plane: Literal["free", "horizontal"] = "free"
    altitude_m: float | None = Field(None, gt=0, le=10000)
    altitude_band_m: tuple[float, float] | None = None
    altitude_band_gain_n_per_m: float = Field(0.3, gt=0, le=10)   # k_B of the band's pull
    altitude_rate_rps: float = Field(1.0, gt=0, le=20)     # omega of the altitude PD law
    altitude_sat_m: float = Field(3.0, gt=0, le=100)        # error at which it saturates
    # weak pull of each vehicle toward its slot r(t) + c_i (the virtual leader; item 23)
    slot_gain_n_per_m: float = Field(0.3, ge=0, le=10)
    slot_sat_m: float = Field(3.0, gt=0, le=1000)

    @model_validator(mode="before")
    @classmethod
    def _uniform_from_shape(cls, data):
        # desired_m stays the one number code without a pair table reads: with a shape it
        # is the spacing (custom: the closest two slots)
        if isinstance(data, dict) and data.get("desired_m") is None and isinstance(
                data.get("shape"), dict):
            sh = data["shape"]
            spacing = sh.get("spacing_m")
            if spacing is None and sh.get("points_enu_m"):
                try:
                    pts = np.asarray(sh["points_enu_m"], float)
                    i, j = np.triu_indices(len(pts), 1)
                    spacing = float(np.linalg.norm(pts[i] - pts[j], axis=1).min()) if len(i) else 1.0
                except (TypeError, ValueError):
                    spacing = None
            if spacing is not None:
                data = {**data, "desired_m": spacing}
        return data

    @model_validator(mode="after")
    def _one_source(self):
        if self.desired_m is None:
            raise ValueError("give desired_m or shape")
        if self.plane == "horizontal" and self.altitude_m is None:
            raise ValueError("plane horizontal needs altitude_m (above the ground)")
        if self.altitude_band_m is not None:
            lo, hi = self.altitude_band_m
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi <= 10000):
                raise ValueError(f"altitude_band_m {list(self.altitude_band_m)}: need "
                                 f"0 < lo < hi <= 10000 (metres above home)")
            if self.plane == "horizontal" and not lo <= self.altitude_m <= hi:
                raise ValueError(f"altitude_m {self.altitude_m:g} is outside altitude_band_m "
                                 f"{list(self.altitude_band_m)}")
        return self

    @property
    def uniform_m(self) -> float:
        """The one d_ij of ``desired_m``, else the shape's spacing (or 0 for custom)."""
        if self.desired_m is not None:
            return self.desired_m
        return self.shape.spacing_m or 0.0


class RouteCfg(_Model):
    """The virtual leader's route (swarmctl/control/reference.py): the formation's
    centroid from where it starts through ``waypoints_enu_m`` at ``speed_mps``."""

    waypoints_enu_m: list[Vec3] = Field(min_length=1)
    speed_mps: float = Field(gt=0, le=100)
    loop: bool = False
    start_s: float = Field(0.0, ge=0)        # simulated / vehicle time after engagement

    @field_validator("waypoints_enu_m")
    @classmethod
    def _finite_points(cls, v):
        for pt in v:
            _finite(pt)
        return v


SIM_DURATION_MAX_S = 1e5    # a simulation's length (its recording is sized by it)


class SimCfg(_Model):
    duration_s: float = Field(150.0, gt=0, le=SIM_DURATION_MAX_S)
    dt_s: float = Field(0.001, gt=0, le=0.1)
    model: Literal["point-mass", "6dof"] = "point-mass"
    record_hz: float = Field(50.0, gt=0)
    ground_z_m: float | None = None
    wind: WindCfg | None = None     # mean wind + turbulence (swarmctl/domain/wind.py)


class BusSecurityCfg(_Model):
    """Mutual TLS + access control of the bus (docs/security.md): a key directory of
    `swarmctl keys init` (the identity each command needs is picked from it), or the
    files of one identity. Relative paths are taken from the config file's directory;
    the files are checked when a command opens its session (swarmctl.security.setup)."""

    keys: str | None = None      # key directory (ca.pem, swarm.json, <identity>.pem/.key)
    ca: str | None = None        # or: the swarm CA certificate,
    cert: str | None = None      # this host's certificate
    key: str | None = None       # and its private key
    roster: str | None = None    # swarm.json (default: next to ca)

    @model_validator(mode="after")
    def _one_source(self):
        files = [self.ca, self.cert, self.key]
        if self.keys is None and not all(files):
            raise ValueError("give keys (a key directory) or all of ca, cert, key")
        if self.keys is not None and any(files):
            raise ValueError("give keys or ca/cert/key, not both")
        return self


class BusCfg(_Model):
    """Neighbour bus: Zenoh endpoints and the simulated radio on top of it."""

    neighbour_timeout_s: float = Field(0.5, gt=0, le=60)
    loss_prob: float = Field(0.0, ge=0, le=1)
    latency_s: float = Field(0.0, ge=0, le=5)
    jitter_s: float = Field(0.0, ge=0, le=5)
    seed: int = 0
    router: str | None = None            # e.g. tcp/192.0.2.1:7447 for multi-host swarms
    # spatial layout (swarmctl/bus/cells.py): a state is keyed by the cell of the swarm frame
    # holding the vehicle, each agent listens to the cells within Delta + margin of itself.
    # cell_margin_m >= relative speed x (control period + subscription latency): 30 m/s x 0.1 s
    spatial: bool = True
    cell_m: float | None = Field(None, gt=0, le=1e5)   # None: comm_radius_m + 2 cell_margin_m
    cell_margin_m: float = Field(3.0, gt=0, le=1e4)

    def cell_side_m(self, comm_radius_m: float) -> float:
        return self.cell_m if self.cell_m is not None else comm_radius_m + 2 * self.cell_margin_m
    security: BusSecurityCfg | None = None   # mutual TLS + access control (docs/security.md)
    # plausibility of heard states (swarmctl/bus/filters.py): jumps beyond v_max dt + margin,
    # speeds beyond the airframe's max_speed_mps, samples this much later than usual
    plausibility: bool = True
    plausibility_margin_m: float = Field(2.0, ge=0, le=1000)
    max_delay_s: float = Field(1.0, gt=0, le=60)


class FenceCfg(_Model):
    """A geofence: the vertical cylinder every vehicle stays inside (swarm frame), kept by
    the safety layer like the floor (docs/paper-mapping.md item 35)."""

    centre_enu_m: tuple[float, float]
    radius_m: float = Field(gt=0, le=1e5)
    _f = field_validator("centre_enu_m")(_finite)


class MissionCfg(_Model):
    """Lifecycle of each agent."""

    ready_timeout_s: float = Field(60.0, gt=0)   # wait for neighbours at the start point
    start_tolerance_m: float = Field(1.5, gt=0)
    engage_delay_s: float = Field(2.0, ge=0, le=30)  # all ready -> controller engaged (vehicle time)
    hover_estimator: bool = True                 # estimate the hover throttle in flight (agent/hover.py)
    # rejoin: fly toward the lost initial neighbours' last heard positions (rejoin_speed_mps)
    # for up to rejoin_timeout_s, then hold
    on_all_neighbours_lost: Literal["rejoin", "hold", "land"] = "rejoin"
    rejoin_speed_mps: float = Field(3.0, gt=0, le=20)
    rejoin_timeout_s: float = Field(60.0, gt=0, le=3600)
    on_invariant_breach: Literal["hold", "land"] = "hold"
    allow_param_set: bool = False                # may the agent fix autopilot params itself
    auto_arm: bool | None = None                 # arm after preflight; None: on for `run`, off for `agent`
    status_hz: float = Field(2.0, gt=0, le=50)
    # monitor alert: obstacle closing speed (None: the measured envelope of the law flown)
    obstacle_envelope_mps: float | None = Field(None, gt=0, le=200)
    min_height_m: float = Field(2.0, ge=0, le=1000)  # floor of the safety layer, above each home
    # ceiling of the safety layer, above each home (None: none); must be above min_height_m
    max_height_m: float | None = Field(None, gt=0, le=10000)
    route: RouteCfg | None = None                # the formation's route (virtual leader)
    fence: FenceCfg | None = None                # a cylinder to stay inside (None: none)
    # the take-off join from vehicles[].home_enu_m (swarmctl/domain/takeoff.py): the distance
    # kept beyond min_separation_m, the speed of its horizontal and of its vertical legs
    takeoff_margin_m: float = Field(2.0, gt=0, le=100)
    takeoff_speed_mps: float = Field(3.0, gt=0, le=30)
    takeoff_climb_mps: float = Field(1.5, gt=0, le=10)

    @model_validator(mode="after")
    def _ceiling_above_floor(self):
        if self.max_height_m is not None and not self.max_height_m > self.min_height_m:
            raise ValueError(f"mission.max_height_m ({self.max_height_m:g} m) must be above "
                             f"mission.min_height_m ({self.min_height_m:g} m): the ceiling "
                             "of the safety layer sits above its floor")
        return self


class ScenarioCfg(_Model, CommRadii):
    schema_: Literal["swarmctl.config/1"] = Field("swarmctl.config/1", alias="schema")
    swarm: Swarm = Swarm()
    geometry: GeometryCfg
    formation: FormationCfg
    controller: ControllerCfg = ControllerCfg()
    airframe: AirframeCfg = AirframeCfg()
    vehicles: list[VehicleCfg] = Field(min_length=1)
    obstacles: list[ObstacleCfg] = []
    sim: SimCfg = SimCfg()
    bus: BusCfg = BusCfg()
    mission: MissionCfg = MissionCfg()
    cases: dict[str, dict] = {}
    default_case: str | None = None
    case: str | None = None

    @model_validator(mode="after")
    def _ids_unique(self):
        ids = [v.id for v in self.vehicles]
        if len(set(ids)) != len(ids):
            dup = sorted({i for i in ids if ids.count(i) > 1})
            raise ValueError(f"vehicles: id {', '.join(map(str, dup))} used more than once "
                             f"(ids {ids})")
        # mixed fleets: per-vehicle airframes are flown as given, except what the simulator
        # and the bridge hold once per swarm (the attitude law) or all-or-nothing (motor lag,
        # torque limits): a mixture would silently take one vehicle's value for all
        afs = [v.airframe or self.airframe for v in self.vehicles]
        # (the autopilots' laws, px4 and ardupilot, are per vehicle; the paper's one per swarm)
        paper = [a for a in afs if a.att_law in ("pd", "finite_time")]
        for name, what in (("att_law", "the paper's attitude law"), ("att_zeta1", "att_zeta1")):
            vals = {getattr(a, name) for a in paper}
            if len(vals) > 1:
                raise ValueError(f"vehicles: airframes differ in {name} ({', '.join(map(str, sorted(vals)))}): "
                                 f"{what} is one per swarm")
        if len({a.motor_tau_s > 0 for a in afs}) > 1:
            raise ValueError("vehicles: airframes mix motor_tau_s > 0 and 0: give every one a motor lag "
                             "or none")
        if len({a.torque_max_nm is None for a in afs}) > 1:
            raise ValueError("vehicles: airframes mix torque_max_nm and none: give every one a limit "
                             "or none")
        sh = self.formation.shape
        if sh is not None and sh.type == "custom" and len(sh.points_enu_m) != len(self.vehicles):
            raise ValueError(f"formation: shape custom has {len(sh.points_enu_m)} points for "
                             f"{len(self.vehicles)} vehicles (one per vehicle, in vehicle order)")
        oids = [o.id for o in self.obstacles]
        if len(set(oids)) != len(oids):
            dup = sorted({i for i in oids if oids.count(i) > 1})
            raise ValueError(f"obstacles: id {', '.join(dup)} used more than once")
        self._check_comm_radii()        # Delta_i, and the bus cell against the largest
        cell = self.bus.cell_side_m(self.comm_max_m)
        if not self.bus.cell_margin_m < cell / 4:
            raise ValueError(f"bus: cell_margin_m ({self.bus.cell_margin_m:g}) must be < "
                             f"cell_m / 4 ({cell / 4:g})")
        return self

    # --- derived arrays ---------------------------------------------------
    @property
    def vehicle_ids(self) -> list[int]:
        return [v.id for v in self.vehicles]

    @property
    def has_homes(self) -> bool:
        return any(v.home_enu_m is not None for v in self.vehicles)

    def home_positions(self, ground_z_m: float) -> np.ndarray:
        """(N,3) homes: home_enu_m ([E, N] at ``ground_z_m``), else below start_enu_m."""
        out = []
        for v in self.vehicles:
            h = v.home_enu_m if v.home_enu_m is not None else v.start_enu_m[:2]
            out.append((h[0], h[1], h[2] if len(h) == 3 else ground_z_m))
        return np.array(out, float)

    def airframe_of(self, v: VehicleCfg) -> AirframeCfg:
        return v.airframe or self.airframe

    def start_positions(self) -> np.ndarray:
        return np.array([v.start_enu_m for v in self.vehicles], float)

    def slot_offsets(self) -> np.ndarray | None:
        """(N,3) slot offsets c_i of ``formation.shape`` (centroid 0), None without a shape."""
        sh = self.formation.shape
        if sh is None:
            return None
        from ..control.shapes import slot_offsets
        return slot_offsets(sh.type, len(self.vehicles), sh.spacing_m, math.radians(sh.heading_deg),
                            sh.points_enu_m)

    def desired_pair_m(self, pairs_i, pairs_j) -> np.ndarray:
        ids = self.vehicle_ids
        off = self.slot_offsets()
        if off is not None:
            from ..control.shapes import desired_from_offsets
            d = desired_from_offsets(off, np.asarray(pairs_i, int), np.asarray(pairs_j, int),
                                     self.pair_comm_m(pairs_i, pairs_j))
        else:
            d = np.full(len(pairs_i), self.formation.desired_m, float)
        for k, (a, b) in enumerate(zip(pairs_i, pairs_j)):
            key = f"{min(ids[a], ids[b])}-{max(ids[a], ids[b])}"
            if key in self.formation.pairs:
                d[k] = self.formation.pairs[key]
        return d
