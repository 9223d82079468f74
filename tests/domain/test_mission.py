"""A config's mission terms (swarmctl/domain/mission.py): when there is a plan, its
parameters, start, hold and route from the config's fields, the reference's speed and
acceleration bounds from the envelope and the braking share, and the centroid anchor of
item 32. configs/paper-6dof.yaml: starts (-40,-30,0), (-15,-40,5), (0,-40,0), centroid
(-18.33, -36.67, 1.67), ground at -30 m."""
from pathlib import Path

import numpy as np
import pytest

from swarmctl import config
from swarmctl.config import ConfigError, G_MPS2
from swarmctl.control.band import AltitudeBand
from swarmctl.control.reference import Hold, MissionParams
from swarmctl.control.safety import envelope_accel_mps2
from swarmctl.domain.mission import (RULE, StallRule, arrival_tolerance_m, flight_plan,
                                     ground_plane_z, limits_of, plan, with_slots)

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
CENTROID = np.array([-55.0, -110.0, 5.0]) / 3
ROUTE = "mission.route={waypoints_enu_m: [[0, -36.67, 1.67], [0, 0, 1.67]], speed_mps: 3}"


def _cfg(name="paper-6dof.yaml", *overrides):
    return config.load(CONFIGS / name, overrides=["obstacles=[]", *overrides])


def _omni(cfg):
    """The smallest omnidirectional acceleration of the airframes' envelopes."""
    afs = [cfg.airframe_of(v) for v in cfg.vehicles]
    m = np.array([a.mass_kg for a in afs])
    omni, _ = envelope_accel_mps2(m, np.array([a.thrust_min_mg for a in afs]) * m * G_MPS2,
                                  np.array([a.thrust_max_mg for a in afs]) * m * G_MPS2,
                                  np.radians([a.tilt_max_deg for a in afs]))
    return float(np.min(omni))


def test_no_mission_terms_no_plan():
    cfg = _cfg()
    assert plan(cfg) is None and ground_plane_z(cfg) == -30.0
    assert ground_plane_z(_cfg("paper.yaml")) is None


def test_reference_limits_keep_the_braking_share_and_the_detection_range():
    """a_max = (1 - 0.7) a_omni; v_max = sqrt(2 (0.7 a_omni)(R - D_o)) with R = Delta = 50 m
    and D_o = delta_o + eps + margin = 5.4 m; a detection range of 30 m and a 1 m margin:
    R - D_o = 30 - 6.1."""
    cfg = _cfg()
    a = _omni(cfg)
    lim = limits_of(cfg)
    assert lim.accel_max_mps2 == pytest.approx(0.3 * a)
    assert lim.speed_max_mps == pytest.approx(np.sqrt(2 * 0.7 * a * 44.6))
    cfg = _cfg("paper-6dof.yaml", "geometry.obstacle_detection_m=30", "controller.safety.margin_m=1",
               "controller.safety.brake_fraction=0.5")
    lim = limits_of(cfg)
    assert lim.accel_max_mps2 == pytest.approx(0.5 * a)
    assert lim.speed_max_mps == pytest.approx(np.sqrt(2 * 0.5 * a * 23.9))


def test_reference_limits_take_the_weakest_airframe():
    """configs/mixed-fleet.yaml: the small airframes (0.35 kg, 30 deg tilt) bound the rest."""
    cfg = _cfg("mixed-fleet.yaml")
    assert limits_of(cfg).accel_max_mps2 == pytest.approx(0.3 * _omni(cfg))
    big = _cfg("mixed-fleet.yaml", "vehicles.3.airframe=null", "vehicles.4.airframe=null")
    assert _omni(cfg) < _omni(big)


def test_a_route_plan_starts_at_the_centroid_and_holds_there_before_it():
    """mission.route: the route from the start centroid through its waypoints at 3 m/s from
    t = 0 (start_s), not looped, at the reference's a_max; the hold point the centroid."""
    cfg = _cfg("paper-6dof.yaml", ROUTE)
    p = plan(cfg, "f.yaml")
    assert p.params == MissionParams(slot_gain_n_per_m=0.0, slot_sat_m=3.0)   # no shape: k_c 0
    assert p.slots_enu_m is None and p.limits == limits_of(cfg)
    assert np.allclose(p.hold.point_enu_m, CENTROID) and isinstance(p.hold, Hold)
    r = p.route
    assert np.allclose(r.start_enu_m, CENTROID) and r.speed_mps == 3.0 and r.t_start_s == 0.0
    assert r.waypoints_enu_m == ((0.0, -36.67, 1.67), (0.0, 0.0, 1.67)) and r.loop is False
    assert r.accel_max_mps2 == pytest.approx(p.limits.accel_max_mps2)
    # the reference in force: the route, or the one installed by a command
    pos, vel, _ = p.reference(0.0)
    assert np.allclose(pos, CENTROID) and np.allclose(vel, 0.0)
    other = Hold((1.0, 2.0, 3.0))
    assert np.allclose(p.reference(100.0, active=other)[0], [1, 2, 3])
    assert np.allclose(p.reference(1e6)[0], [0.0, 0.0, 1.67])      # at the route's end
    looped = plan(_cfg("paper-6dof.yaml", "mission.route={waypoints_enu_m: [[0, -36.67, 1.67], "
                       "[0, 0, 1.67], [-18, -10, 1.67]], speed_mps: 3, loop: true, start_s: 5}"))
    assert looped.route.loop is True and looped.route.t_start_s == 5.0


def test_a_plan_without_a_route_holds_the_centroid():
    """A band alone: the reference rests at the start centroid."""
    p = plan(_cfg("paper-6dof.yaml", "formation.altitude_band_m=[25,35]"))
    assert p.route is None and p.params.band == AltitudeBand(25.0, 35.0, 0.3, 3.0)
    assert np.allclose(p.reference(50.0)[0], CENTROID)


def test_a_level_formation_flies_at_its_altitude_above_the_ground():
    """plane: horizontal, altitude_m 20 over ground -30: the start (and hold) at z = -10;
    the level flag and the altitude law's rate and saturation from the config."""
    p = plan(_cfg("paper-6dof.yaml", "formation.plane=horizontal", "formation.altitude_m=20",
                  "formation.altitude_rate_rps=2", "formation.altitude_sat_m=4"))
    assert p.params.level is True and p.params.omega_rps == 2.0 and p.params.altitude_sat_m == 4.0
    assert np.allclose(p.hold.point_enu_m, [CENTROID[0], CENTROID[1], -10.0])
    with pytest.raises(ConfigError) as exc:
        plan(_cfg("paper.yaml", "formation.plane=horizontal", "formation.altitude_m=20"), "p.yaml")
    assert str(exc.value) == ("p.yaml: formation: altitudes are measured from sim.ground_z_m; "
                              "set it (the ground plane in the swarm frame)")


def test_a_shape_brings_its_slots_and_slot_gain():
    """formation.shape: the slot offsets and k_c of the config (without a shape k_c is 0)."""
    cfg = _cfg("paper-6dof.yaml", "formation.shape={type: line, spacing_m: 20}",
               "formation.slot_gain_n_per_m=0.5", "formation.slot_sat_m=7")
    p = plan(cfg)
    assert p.params.slot_gain_n_per_m == 0.5 and p.params.slot_sat_m == 7.0
    assert np.allclose(p.slots_enu_m, cfg.slot_offsets())


def test_a_route_too_fast_for_the_braking_is_refused_naming_the_route():
    cfg = _cfg("paper-6dof.yaml", ROUTE.replace("speed_mps: 3", "speed_mps: 90"))
    with pytest.raises(ConfigError) as exc:
        plan(cfg, "f.yaml")
    assert str(exc.value).startswith("f.yaml: mission.route: speed 90 m/s exceeds ")
    cfg = _cfg("paper-6dof.yaml", ROUTE, "controller.safety.brake_fraction=1")
    with pytest.raises(ConfigError, match=r"^<config>: mission.route: no acceleration left"):
        plan(cfg)


def test_plan_checks_the_fence_and_the_route_heights():
    """Both refusals come from the plan, even of a config with no other mission terms."""
    with pytest.raises(ConfigError, match="mission.fence"):
        plan(_cfg("paper-6dof.yaml", "mission.fence={centre_enu_m: [-18.33, -36.67], radius_m: 10}"))
    with pytest.raises(ConfigError, match="waypoint 0 is 1.0 m above the ground"):
        plan(_cfg("paper-6dof.yaml", "mission.route={waypoints_enu_m: [[0, 0, -29]], speed_mps: 3}"))
    with pytest.raises(ConfigError, match="start centroid"):
        plan(_cfg("paper-6dof.yaml", "formation.altitude_band_m=[10,20]"))
    with pytest.raises(ConfigError, match="mission.route waypoint 0 is 40.0 m"):
        plan(_cfg("paper-6dof.yaml", "formation.altitude_band_m=[25,35]",
                  "mission.route={waypoints_enu_m: [[0, 0, 10]], speed_mps: 3}"))


def test_the_anchor_holds_a_plain_config_at_its_take_off_centroid():
    """Observer on (the 6-DOF default) and anchor gain 0.3: a config without mission terms
    gets a hold at the centroid with the anchor's gain and saturation."""
    p = flight_plan(_cfg("paper-6dof.yaml", "controller.disturbance.anchor_sat_m=4"))
    assert p.route is None and p.slots_enu_m is None
    assert np.allclose(p.hold.point_enu_m, CENTROID)
    assert p.params.anchor_gain_n_per_m == 0.3 and p.params.anchor_sat_m == 4.0
    assert p.limits == limits_of(_cfg())
    assert flight_plan(_cfg(), observer_on=False) is None
    assert flight_plan(_cfg("paper-6dof.yaml", "sim.model=point-mass")) is None
    assert flight_plan(_cfg("paper-6dof.yaml", "sim.model=point-mass"), observer_on=True) \
        .params.anchor_gain_n_per_m == 0.3
    assert flight_plan(_cfg("paper-6dof.yaml", "controller.disturbance.anchor_gain_n_per_m=0")) \
        is None


def test_the_anchor_acts_only_where_no_slot_term_does():
    """With a route it is added to the plan; a shape with k_c > 0 anchors every vehicle to
    its slot already (no anchor); with k_c = 0 the anchor is added."""
    p = flight_plan(_cfg("paper-6dof.yaml", ROUTE))
    assert p.route is not None and p.params.anchor_gain_n_per_m == 0.3
    shape = "formation.shape={type: line, spacing_m: 20}"
    p = flight_plan(_cfg("paper-6dof.yaml", shape))
    assert p.params.anchor_gain_n_per_m == 0.0 and p.params.slot_gain_n_per_m == 0.3
    p = flight_plan(_cfg("paper-6dof.yaml", shape, "formation.slot_gain_n_per_m=0"))
    assert p.params.anchor_gain_n_per_m == 0.3
    p = flight_plan(_cfg("paper-6dof.yaml", ROUTE), observer_on=False)
    assert p.params.anchor_gain_n_per_m == 0.0


def test_with_slots_installs_new_offsets():
    p = plan(_cfg("paper-6dof.yaml", ROUTE))
    q = with_slots(p, [[1, 0, 0], [0, 1, 0], [-1, -1, 0]])
    assert q.slots_enu_m.dtype == float and np.array_equal(q.slots_enu_m[2], [-1.0, -1.0, 0.0])
    assert q.route == p.route and with_slots(q, None).slots_enu_m is None


def test_the_weakest_direction_of_the_envelope_bounds_the_reference():
    """a_omni = min(side, up, down) / m: with T_max = 1.3 m g the climb binds, (1.3 cos 35 - 1)
    g; with T_min = 0.9 m g the descent, (1 - 0.9) g; a_max = 0.3 of it."""
    cos35 = np.cos(np.radians(35.0))
    lim = limits_of(_cfg("paper-6dof.yaml", "airframe.thrust_max_mg=1.3"))
    assert lim.accel_max_mps2 == pytest.approx(0.3 * G_MPS2 * (1.3 * cos35 - 1.0))
    lim = limits_of(_cfg("paper-6dof.yaml", "airframe.thrust_min_mg=0.9"))
    assert lim.accel_max_mps2 == pytest.approx(0.3 * G_MPS2 * 0.1)


def test_the_refusals_name_the_source():
    """The fence's, the route heights' and the plan's own refusals start with the source
    given (default "<config>"), through plan and flight_plan alike."""
    fence = "mission.fence={centre_enu_m: [-18.33, -36.67], radius_m: 10}"
    low = "mission.route={waypoints_enu_m: [[0, 0, -29]], speed_mps: 3}"
    for fn in (plan, flight_plan):
        for bad in (fence, low):
            with pytest.raises(ConfigError, match=r"^f\.yaml: "):
                fn(_cfg("paper-6dof.yaml", bad), source="f.yaml")
            with pytest.raises(ConfigError, match=r"^<config>: "):
                fn(_cfg("paper-6dof.yaml", bad))


def test_a_route_has_arrived_within_3_m_or_a_tenth_of_its_length():
    """The arrival rule the live monitor and the run report share: the centroid at rest
    within max(3 m, 10 % of the route flown) of the goal; 15 s to settle after the end."""
    assert arrival_tolerance_m(10.0) == 3.0 and arrival_tolerance_m(30.0) == 3.0
    assert arrival_tolerance_m(44.0) == pytest.approx(4.4)
    assert arrival_tolerance_m(20.0, StallRule(tolerance_min_m=1.0, tolerance_fraction=0.2)) \
        == pytest.approx(4.0)
    assert (RULE.settle_s, RULE.floor_band_m) == (15.0, 0.5)
