"""The config's sections and their rules (swarmctl/config/models.py): each validator at
both sides of its bound, with the refusal's text, and the arrays a ScenarioCfg derives."""
import re
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from swarmctl import config
from swarmctl.control.position import Geometry
from swarmctl.config import (BusCfg, BusSecurityCfg, ConfigError, ControllerCfg, FormationCfg,
                             GeometryCfg, MissionCfg, RouteCfg, ShapeCfg, VehicleCfg)

PAPER = str(Path(__file__).resolve().parents[1] / "configs" / "paper-6dof.yaml")
GEO = dict(comm_radius_m=50.0, min_separation_m=5.0, obstacle_min_separation_m=5.0,
           obstacle_active_m=15.0)


def _refused(cls, text, **kw):
    with pytest.raises(ValidationError, match=re.escape(text)):
        cls(**kw)


def _load_refused(*overrides) -> str:
    with pytest.raises(ConfigError) as exc:
        config.load(PAPER, overrides=["obstacles=[]", *overrides])
    return str(exc.value)


def test_geometry_orders_its_radii():
    """delta < Delta and delta_o < d_o, strictly; the Geometry of (6)-(13) in its order."""
    g = GeometryCfg(**{**GEO, "min_separation_m": 49.9})
    assert g.to_geometry() == Geometry(49.9, 50.0, 5.0, 15.0)
    _refused(GeometryCfg, "min_separation_m must be < comm_radius_m", **{**GEO, "min_separation_m": 50.0})
    _refused(GeometryCfg, "obstacle_min_separation_m must be < obstacle_active_m",
             **{**GEO, "obstacle_min_separation_m": 15.0})
    GeometryCfg(**{**GEO, "obstacle_min_separation_m": 14.9})


def test_controller_gains_carry_every_gain_and_the_eps():
    c = ControllerCfg(alpha1=1.5, k_r=2.0, beta_n=0.2, filter_lambda_s=0.07)
    g = c.to_gains(0.25)
    assert g.eps_m == 0.25 and g.alpha1 == 1.5 and g.k_r == 2.0 and g.beta_n == 0.2
    assert g.filter_lambda_s == 0.07 and g.k_a == 4.0


def test_vehicle_home_and_mavlink_sysid():
    """A home is [E, N] or [E, N, U]; the MAVLink id is sysid, else the id up to 250 and
    (id - 1) % 250 + 1 above (251 -> 1, 500 -> 250, 501 -> 1)."""
    v = dict(id=1, start_enu_m=(0, 0, 0))
    assert VehicleCfg(**v, home_enu_m=(1, 2)).home_enu_m == (1.0, 2.0)
    assert VehicleCfg(**v, home_enu_m=(1, 2, 3)).home_enu_m == (1.0, 2.0, 3.0)
    _refused(VehicleCfg, "give [E, N] or [E, N, U] (m), got 4 numbers", **v, home_enu_m=(1, 2, 3, 4))
    _refused(VehicleCfg, "got 1 numbers", **v, home_enu_m=(1,))
    for vid, sysid in ((1, 1), (250, 250), (251, 1), (500, 250), (501, 1)):
        assert VehicleCfg(id=vid, start_enu_m=(0, 0, 0)).mavlink_sysid == sysid
    assert VehicleCfg(id=300, sysid=7, start_enu_m=(0, 0, 0)).mavlink_sysid == 7


def test_shapes_need_their_spacing_or_points():
    _refused(ShapeCfg, "custom shape needs points_enu_m (one [x, y, z] per vehicle)", type="custom")
    _refused(ShapeCfg, "shape ring needs spacing_m", type="ring")
    assert ShapeCfg(type="custom", points_enu_m=[(0, 0, 0)]).spacing_m is None
    assert ShapeCfg(type="line", spacing_m=3.0).spacing_m == 3.0


def test_formation_distance_from_its_shape():
    """Without desired_m a shape's spacing is d_ij; a custom shape's closest two slots
    (|(3, 4, 0)| = 5 m); one custom slot: 1 m; neither: refused."""
    assert FormationCfg(shape={"type": "grid", "spacing_m": 12.0}).desired_m == 12.0
    f = FormationCfg(shape={"type": "custom", "points_enu_m": [[0, 0, 0], [3, 4, 0], [20, 0, 0]]})
    assert f.desired_m == 5.0 and f.uniform_m == 5.0
    assert FormationCfg(shape={"type": "custom", "points_enu_m": [[0, 0, 0]]}).desired_m == 1.0
    assert FormationCfg(desired_m=30, shape={"type": "line", "spacing_m": 12.0}).desired_m == 30
    _refused(FormationCfg, "give desired_m or shape")
    # unreadable custom points: no distance from them, the points' own error is reported
    _refused(FormationCfg, "shape.points_enu_m", shape={"type": "custom", "points_enu_m": "x"})


def test_a_level_formation_needs_its_altitude_inside_its_band():
    _refused(FormationCfg, "plane horizontal needs altitude_m (above the ground)", desired_m=10,
             plane="horizontal")
    for alt in (20.0, 40.0):
        FormationCfg(desired_m=10, plane="horizontal", altitude_m=alt, altitude_band_m=(20, 40))
    _refused(FormationCfg, "altitude_m 40.1 is outside altitude_band_m [20.0, 40.0]", desired_m=10,
             plane="horizontal", altitude_m=40.1, altitude_band_m=(20, 40))
    _refused(FormationCfg, "altitude_m 19.9 is outside", desired_m=10, plane="horizontal",
             altitude_m=19.9, altitude_band_m=(20, 40))


@pytest.mark.parametrize("band, ok", [((0.0, 10.0), False), ((0.1, 10.0), True),
                                      ((10.0, 10.0), False), ((10.0, 9.0), False),
                                      ((10.0, 10000.0), True), ((10.0, 10000.1), False)])
def test_the_band_is_between_the_ground_and_ten_kilometres(band, ok):
    if ok:
        assert FormationCfg(desired_m=10, altitude_band_m=band).altitude_band_m == band
    else:
        with pytest.raises(ValidationError, match=re.escape(
                "need 0 < lo < hi <= 10000 (metres above home)")):
            FormationCfg(desired_m=10, altitude_band_m=band)


def test_route_waypoints_are_finite():
    with pytest.raises(ValidationError, match="finite number"):
        RouteCfg(waypoints_enu_m=[(0, 0, 0), (1, float("nan"), 0)], speed_mps=3)
    assert RouteCfg(waypoints_enu_m=[(0, 0, 0)], speed_mps=3).waypoints_enu_m == [(0.0, 0.0, 0.0)]


def test_bus_security_is_a_key_directory_or_three_files():
    assert BusSecurityCfg(keys="k").keys == "k"
    assert BusSecurityCfg(ca="a", cert="b", key="c").cert == "b"
    _refused(BusSecurityCfg, "give keys (a key directory) or all of ca, cert, key", ca="a", cert="b")
    _refused(BusSecurityCfg, "give keys (a key directory) or all of ca, cert, key")
    _refused(BusSecurityCfg, "give keys or ca/cert/key, not both", keys="k", ca="a")


def test_bus_cell_is_delta_plus_two_margins_unless_given():
    assert BusCfg().cell_side_m(50.0) == 56.0
    assert BusCfg(cell_margin_m=5.0).cell_side_m(40.0) == 50.0
    assert BusCfg(cell_m=80.0).cell_side_m(50.0) == 80.0


def test_the_ceiling_sits_above_the_floor():
    assert MissionCfg(min_height_m=2.0, max_height_m=2.1).max_height_m == 2.1
    _refused(MissionCfg, "mission.max_height_m (2 m) must be above mission.min_height_m (2 m): "
             "the ceiling of the safety layer sits above its floor", min_height_m=2.0, max_height_m=2.0)


def test_vehicle_and_obstacle_ids_are_unique():
    msg = _load_refused("vehicles.1.id=1", "vehicles.2.id=1")
    assert msg.endswith("vehicles: id 1 used more than once (ids [1, 1, 1])"), msg
    msg = _load_refused("obstacles=[{id: a, path: {type: constant, start_enu_m: [90, 90, 0], "
                        "velocity_enu_mps: [0, 0, 0]}}, {id: a, path: {type: constant, "
                        "start_enu_m: [95, 90, 0], velocity_enu_mps: [0, 0, 0]}}]")
    assert msg.endswith("obstacles: id a used more than once"), msg


def test_per_vehicle_airframes_agree_on_what_is_one_per_swarm():
    """The paper's attitude law and att_zeta1 are one per swarm; motor lag and torque limits
    all or none; the autopilots' laws per vehicle."""
    assert _load_refused("vehicles.0.airframe={att_kp: 400, att_kd: 40, att_zeta1: 0.5}").endswith(
        "vehicles: airframes differ in att_zeta1 (0.5, 0.8): att_zeta1 is one per swarm")
    assert _load_refused("vehicles.0.airframe={att_kp: 400, att_kd: 40, motor_tau_s: 0}").endswith(
        "vehicles: airframes mix motor_tau_s > 0 and 0: give every one a motor lag or none")
    assert _load_refused("vehicles.0.airframe={att_kp: 400, att_kd: 40, torque_max_nm: [1, 1, 1]}"
                         ).endswith("vehicles: airframes mix torque_max_nm and none: give every "
                                    "one a limit or none")
    cfg = config.load(PAPER, overrides=["obstacles=[]", "airframe=px4-sih",
                                        "vehicles.0.airframe={preset: arducopter-sitl, "
                                        "motor_tau_s: 0.02}"])
    assert [cfg.airframe_of(v).att_law for v in cfg.vehicles] == ["ardupilot", "px4", "px4"]


def test_a_custom_shape_has_one_point_per_vehicle():
    msg = _load_refused("formation.shape={type: custom, points_enu_m: [[0, 0, 0], [20, 0, 0]]}")
    assert msg.endswith("formation: shape custom has 2 points for 3 vehicles (one per vehicle, in "
                        "vehicle order)"), msg


def test_the_cell_margin_is_under_a_quarter_cell():
    """cell_m 56: a margin of 14 (a quarter) is refused, 13.9 kept."""
    assert _load_refused("bus.cell_m=56", "bus.cell_margin_m=14").endswith(
        "bus: cell_margin_m (14) must be < cell_m / 4 (14)")
    config.load(PAPER, overrides=["bus.cell_m=56", "bus.cell_margin_m=13.9"])


def test_homes_and_ids_derived_from_the_vehicles():
    """Homes [E, N] stand at the given ground, [E, N, U] as given, none below the start."""
    cfg = config.load(PAPER, overrides=["obstacles=[]", "vehicles.0.home_enu_m=[1, 2]",
                                        "vehicles.1.home_enu_m=[-20, -45, 3]"])
    assert cfg.has_homes and cfg.vehicle_ids == [1, 2, 3]
    assert np.array_equal(cfg.home_positions(-30.0), [[1, 2, -30], [-20, -45, 3], [0, -40, -30]])
    assert not config.load(PAPER).has_homes


def test_desired_pairs_from_the_table_the_shape_or_the_one_distance():
    """formation.pairs keys are "smaller id-larger id"; the rest d_ij = desired_m; a shape's
    slot distances (a line at 20 m: 20, 40, 20)."""
    cfg = config.load(PAPER, overrides=["obstacles=[]", "formation.pairs={1-3: 35}"])
    assert cfg.desired_pair_m([0, 2, 1], [1, 0, 2]).tolist() == [40.0, 35.0, 40.0]
    cfg = config.load(PAPER, overrides=["obstacles=[]", "formation.shape={type: line, spacing_m: 20}",
                                        "formation.desired_m=null"])
    assert cfg.desired_pair_m([0, 0, 1], [1, 2, 2]) == pytest.approx([20.0, 40.0, 20.0])
    assert cfg.slot_offsets().shape == (3, 3) and config.load(PAPER).slot_offsets() is None
