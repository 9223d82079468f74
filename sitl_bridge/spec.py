"""Plain, frozen descriptions of what the bridge simulates.

The bridge core takes only these dataclasses; the CLI turns the project's
config file (``swarmctl.config``) into them, so the bridge does not depend on
the config schema.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from sitl_bridge import dynamics
from swarmctl import frames
from swarmctl import ports as port_layout
from swarmctl.control.inner_loop import AUTOPILOT_LAWS, inner_gains

#: PX4 SITL's default home (Zurich), used when no swarm origin is given.
DEFAULT_ORIGIN_LLA = (47.397742, 8.545594, 488.0)
LOCALHOST = "127.0.0.1"


@dataclass(frozen=True)
class AirframeSpec:
    """Physical quadrotor (the plant), independent of the autopilot params.

    ``hover_throttle_true`` is the normalized throttle that really holds the
    vehicle in the air (the autopilot's hover parameter may be wrong, as
    MOT_THST_HOVER is on real ArduCopters). Normalized throttle maps to
    force linearly: ``thrust_n = throttle / hover_throttle_true * m g``,
    clipped at ``thrust_max_n`` (default: the force at throttle 1).
    """

    mass_kg: float = 1.5
    inertia_kgm2: tuple[float, float, float] = (0.029, 0.029, 0.055)
    drag_nspm: tuple[float, float, float] = (0.25, 0.25, 0.35)
    att_kp: float = 144.0          # alpha_5 of (30): 12 rad/s natural frequency
    att_kd: float = 19.2           # alpha_6 of (30): damping 0.8
    att_law: str = "pd"            # pd | finite_time | px4 | ardupilot
    # the px4 / ardupilot law's gains (swarmctl.control.inner_loop); None: the defaults
    inner_gains: object = None
    thrust_tau_s: float = 0.03     # motor spool-up lag (in dynamics)
    torque_max_nm: tuple[float, float, float] = (2.0, 2.0, 0.5)
    hover_throttle_true: float | None = None  # None: the flavour's hover param
    thrust_max_n: float | None = None         # None: thrust at throttle 1


@dataclass(frozen=True)
class PortSpec:
    """Where one vehicle talks.

    ``udp_remote``: where it sends (PX4 SITL: 14540+i for the offboard API);
    ``udp_local``: where it listens/sends from (PX4 SITL: 14580+i);
    ``tcp_listen``: MAVLink TCP server (ArduPilot SITL: 5760+10*i).
    Any of them ``None`` disables that link; port 0 picks a free port.
    """

    udp_remote: tuple[str, int] | None
    udp_local: tuple[str, int] | None
    tcp_listen: tuple[str, int] | None

    @staticmethod
    def ecosystem_defaults(vehicle_id: int, host: str = LOCALHOST) -> "PortSpec":
        """The ``swarmctl.ports`` layout of swarm id ``vehicle_id`` (not its sysid)."""
        return PortSpec(udp_remote=(host, port_layout.vehicle_udp_port(vehicle_id)),
                        udp_local=(host, port_layout.vehicle_udp_local_port(vehicle_id)),
                        tcp_listen=(host, port_layout.vehicle_tcp_port(vehicle_id)))


@dataclass(frozen=True)
class VehicleSpec:
    """One simulated quadrotor with its autopilot.

    The home is ``home_enu_m`` in the swarm ENU frame, or ``home_lla``
    (lat_deg, lon_deg, alt_m) if given (then converted with
    ``frames.lla_to_enu`` around the bridge's swarm origin); the home
    lat/lon/alt is also the EKF origin of LOCAL_POSITION_NED. The vehicle
    starts landed and disarmed at ``start_enu_m`` (default: home).

    ``id`` is the swarm id (1..65535: truth, stats, default ports); ``sysid`` the
    MAVLink system id the autopilot speaks with on its links (1..250; None: ``id``,
    which then must be <= 250). Sysids repeat only across bridge processes: one
    bridge, like one ground station's view of its links, tells vehicles apart by it.
    """

    id: int
    sysid: int | None = None
    flavour: str = "px4"
    home_enu_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    home_lla: tuple[float, float, float] | None = None
    start_enu_m: tuple[float, float, float] | None = None
    start_yaw_enu_rad: float = float(np.pi / 2)   # facing north (NED yaw 0)
    airframe: AirframeSpec = AirframeSpec()
    ports: PortSpec | None = None                 # None: ecosystem defaults
    params: Mapping[str, float] = field(default_factory=dict)  # overrides
    ready_after_s: float = 2.0   # vehicle time until arming is allowed (EKF)
    signing_key: bytes | None = field(default=None, repr=False)  # MAVLink 2 (signing.py)

    @property
    def mavlink_sysid(self) -> int:
        return self.id if self.sysid is None else self.sysid

    def resolved_ports(self) -> PortSpec:
        return self.ports if self.ports is not None else PortSpec.ecosystem_defaults(self.id)

    def resolved_home_enu_m(self, origin_lla) -> np.ndarray:
        if self.home_lla is None:
            return np.array(self.home_enu_m, float)
        lat, lon, alt = self.home_lla
        return np.asarray(frames.lla_to_enu(lat, lon, alt, origin_lla), float).reshape(3)

    def resolved_start_enu_m(self, origin_lla) -> np.ndarray:
        if self.start_enu_m is None:
            return self.resolved_home_enu_m(origin_lla)
        return np.array(self.start_enu_m, float)


@dataclass(frozen=True)
class BridgeOptions:
    """Timing and robustness knobs of one bridge process."""

    origin_lla: tuple[float, float, float] = DEFAULT_ORIGIN_LLA
    ground_z_m: float | None = 0.0
    frame_s: float = 0.02          # control/IO frame; telemetry max rate 1/frame
    physics_dt_s: float = 0.002    # 500 Hz rigid body + inner attitude loop
    speedup: float = 1.0           # real time x speedup (ignored in lockstep)
    lockstep: bool = False
    lockstep_timeout_s: float = 0.1   # wall-clock bound of one lockstep wait (someone streams)
    lockstep_idle_s: float | None = 0.02  # wall time per frame while nobody streams (None: timeout)
    lockstep_max_speedup: float | None = None  # lockstep no faster than this x real time (None: free)
    stream_window_s: float = 0.5   # a vehicle "is streaming" if a setpoint came this recently
    ingress_budget_per_frame: int = 1000   # messages handled per link per frame
    drop_report_period_s: float = 5.0      # STATUSTEXT/log of new drops, vehicle time
    # wind (swarmctl.domain.wind.WindParams; None: still air) and, per served vehicle, the
    # drag on the air-relative velocity ((N,3) rows; None: each airframe's drag_nspm)
    wind: object | None = None
    air_drag_nspm: tuple | None = None

    def validate(self) -> None:
        """ValueError naming the first field that is not a usable number."""
        positive = {"frame_s": self.frame_s, "physics_dt_s": self.physics_dt_s,
                    "speedup": self.speedup, "lockstep_timeout_s": self.lockstep_timeout_s,
                    "stream_window_s": self.stream_window_s,
                    "drop_report_period_s": self.drop_report_period_s}
        if self.lockstep_idle_s is not None:
            positive["lockstep_idle_s"] = self.lockstep_idle_s
        if self.lockstep_max_speedup is not None:
            positive["lockstep_max_speedup"] = self.lockstep_max_speedup
        for name, x in positive.items():
            if not (isinstance(x, (int, float)) and math.isfinite(x) and x > 0):
                raise ValueError(f"BridgeOptions.{name} must be a finite number > 0, got {x!r}")
        if self.physics_dt_s > self.frame_s:
            raise ValueError(f"BridgeOptions.physics_dt_s ({self.physics_dt_s}) is longer than "
                             f"frame_s ({self.frame_s})")
        if not (isinstance(self.ingress_budget_per_frame, int) and self.ingress_budget_per_frame >= 1):
            raise ValueError("BridgeOptions.ingress_budget_per_frame must be an integer >= 1, "
                             f"got {self.ingress_budget_per_frame!r}")
        if self.ground_z_m is not None and not math.isfinite(self.ground_z_m):
            raise ValueError(f"BridgeOptions.ground_z_m must be finite, got {self.ground_z_m!r}")


def airframe_params(specs: list[VehicleSpec], hover_throttle: np.ndarray,
                    ground_z_m: float | None) -> dynamics.AirframeParams:
    """Stack per-vehicle airframes into the dynamics' vectorised params."""
    a = [s.airframe for s in specs]
    mass = np.array([x.mass_kg for x in a])
    tmax = np.array([x.thrust_max_n if x.thrust_max_n is not None
                     else x.mass_kg * dynamics.G_MPS2 / h for x, h in zip(a, hover_throttle)])
    laws = tuple(x.att_law for x in a)
    law = laws[0] if len(set(laws)) == 1 else laws
    gains = tuple(x.inner_gains if x.inner_gains is not None or x.att_law not in AUTOPILOT_LAWS
                  else inner_gains(x.att_law) for x in a)
    return dynamics.AirframeParams(
        mass_kg=mass,
        inertia_kgm2=np.array([x.inertia_kgm2 for x in a], float).reshape(-1, 3),
        drag_nspm=np.array([x.drag_nspm for x in a], float).reshape(-1, 3),
        att_kp=np.array([x.att_kp for x in a]), att_kd=np.array([x.att_kd for x in a]),
        att_law=law if a else "pd", thrust_max_n=tmax,
        inner_gains=gains if any(g is not None for g in gains) else None,
        thrust_tau_s=np.array([x.thrust_tau_s for x in a]),
        torque_max_nm=np.array([x.torque_max_nm for x in a], float).reshape(-1, 3),
        ground_z_m=ground_z_m)
