"""The project's config -> the bridge's vehicle specs (`sitl_bridge.spec`): the one place
the bridge meets the config schema (its core takes only the specs)."""
from __future__ import annotations

import numpy as np

from sitl_bridge.spec import AirframeSpec, PortSpec, VehicleSpec
from swarmctl.config import ConfigError, ScenarioCfg
from swarmctl.signing_key import load_key


def bridge_vehicle_specs(cfg: ScenarioCfg, ground_z_m: float, ports: str = "default",
                         ids=None):
    """Config -> `sitl_bridge.spec.VehicleSpec` per vehicle (only ``ids`` if given: the
    vehicles of one bridge process); ConfigError if two of them share a MAVLink sysid
    (one bridge tells its autopilots apart by it).

    Each vehicle's home is its ``home_enu_m`` (the GPS home the simulated autopilot
    reports, as PX4/ArduPilot take it where they arm), else on the ground below its
    formation start point.
    ``ports``: "default" (the ecosystems' 14540+i / 5760+10i) or "auto" (free
    ports, for tests and parallel runs).
    """
    g = 9.81
    specs = []
    for v in cfg.vehicles:
        if ids is not None and v.id not in ids:
            continue
        af = cfg.airframe_of(v)
        airframe = AirframeSpec(
            mass_kg=af.mass_kg, inertia_kgm2=tuple(af.inertia_kgm2), drag_nspm=tuple(af.drag_nspm),
            att_kp=af.att_kp, att_kd=af.att_kd, att_law=af.att_law, inner_gains=af.inner_gains(),
            thrust_tau_s=max(af.motor_tau_s, 1e-3),
            torque_max_nm=tuple(af.torque_max_nm) if af.torque_max_nm else (2.0, 2.0, 0.5),
            hover_throttle_true=af.hover_thrust, thrust_max_n=af.thrust_max_mg * af.mass_kg * g)
        # the autopilot's hover parameter: the true value unless the config says otherwise
        # (airframe.hover_thrust_param; on real vehicles they differ, MOT_THST_HOVER is learned)
        hover_param = "MPC_THR_HOVER" if v.flavour == "px4" else "MOT_THST_HOVER"
        param_value = af.hover_thrust if af.hover_thrust_param is None else af.hover_thrust_param
        port_spec = None
        if ports == "auto":
            port_spec = PortSpec(udp_remote=None, udp_local=("127.0.0.1", 0),
                                 tcp_listen=("127.0.0.1", 0))
        home = _home_on_ground(cfg, v, ground_z_m)
        specs.append(VehicleSpec(id=v.id, sysid=v.mavlink_sysid, flavour=v.flavour,
                                 home_enu_m=home,
                                 start_yaw_enu_rad=float(np.pi / 2), airframe=airframe,
                                 ports=port_spec, params={hover_param: param_value},
                                 # as if provisioned: the simulated autopilot holds the key
                                 signing_key=(load_key(v.signing_key_file)
                                              if v.signing_key_file else None)))
    _check_sysids(specs)
    return specs


def _check_sysids(specs) -> None:
    seen: dict[int, int] = {}
    for s in specs:
        if s.sysid in seen:
            raise ConfigError(f"vehicles: ids {seen[s.sysid]} and {s.id} both have MAVLink sysid "
                              f"{s.sysid} in one bridge: give one another vehicles[].sysid or "
                              "serve them from separate bridges (sitl-bridge --vehicles)")
        seen[s.sysid] = s.id


def _home_on_ground(cfg: ScenarioCfg, v, ground_z_m: float) -> tuple:
    """The vehicle's home on the simulated ground plane; a home given with a height
    off the ground (the bridge has one ground plane) is refused, naming the field."""
    h = v.home_enu_m if v.home_enu_m is not None else v.start_enu_m[:2]
    if len(h) == 3 and abs(h[2] - ground_z_m) > 0.01:
        k = cfg.vehicles.index(v)
        raise ConfigError(f"vehicles.{k}.home_enu_m (vehicle id {v.id}): U = {h[2]:g} m is not "
                          f"on the simulated ground (sim.ground_z_m: {ground_z_m:g} m); give "
                          f"[E, N] or that height")
    return (float(h[0]), float(h[1]), float(ground_z_m))
