"""Configs are validated once, at load, with errors naming the file and the field."""
import pytest

from swarmctl import config

PAPER = "configs/paper.yaml"


def test_paper_config_loads_with_both_cases():
    a = config.load(PAPER, case="connectivity")
    b = config.load(PAPER, case="comparison")
    assert a.controller.connectivity_preservation and not b.controller.connectivity_preservation
    assert a.geometry.comm_radius_m == 50.0 and a.formation.desired_m == 40.0
    assert a.vehicle_ids == [1, 2, 3]


@pytest.mark.parametrize("override, field", [
    ("airframe.mass_kg=-1", "airframe.mass_kg"),
    ("geometry.comm_radius_m=.nan", "geometry.comm_radius_m: nan is not a finite number"),
    ("vehicles.0.start_enu_m=[1,2]", "vehicles.0.start_enu_m (vehicle id 1)"),
    ("vehicles.2.start_enu_m=[0,.inf,0]", "vehicles.2.start_enu_m.1 (vehicle id 3): inf is not"),
    ("controller.yaw_enu_rad=.nan", "controller.yaw_enu_rad: nan is not a finite number"),
    ("vehicles.1.id=1", "vehicles: id 1 used more than once"),
    ("swarm.name=" + "x" * 33, "swarm.name"),
    ("controller.potential_shape=smooth", "controller.potential_shape"),
    ("geometry.comm_radius_m=20;formation.desired_m=10", "not connected"),  # Assumption 1
    ("formation.desired_m=4", "d_1-2 = 4 m must be > 5 m = delta (Assumption 2)"),
    ("formation.desired_m=55", "must be < 50 m = Delta (Assumption 2)"),
    ("controller.safety.mode=cbf;formation.desired_m=49.95",     # the saturated loop's bound
     "d_1-2 = 49.95 m must be < 49.6 m = Delta - eps - safety.margin_m"),
    ("controller.safety.mode=cbf;formation.desired_m=5.3",
     "d_1-2 = 5.3 m must be > 5.4 m = delta + eps + safety.margin_m"),
    ("vehicles.1.start_enu_m=[-40,-30,2]", "inside min_separation_m"),
    ("controller.bogus=1", "controller.bogus"),
])
def test_bad_config_is_refused_naming_file_and_field(override, field):
    with pytest.raises(config.ConfigError) as exc:
        config.load(PAPER, overrides=override.split(";"))
    msg = str(exc.value)
    assert msg.startswith(PAPER) and field in msg, msg
    assert "\n" not in msg and "Value error" not in msg and ": :" not in msg, msg


def test_obstacle_starting_inside_delta_o_of_a_vehicle_is_refused():
    # vehicle 1 starts at (-40, -30, 0); delta_o = 5 m, measured to the obstacle's surface
    with pytest.raises(config.ConfigError, match="o1 starts 2.00 m from vehicle 1's start"):
        config.load(PAPER, overrides=["obstacles.0.path.start_enu_m=[-37,-30,0]",
                                      "obstacles.0.radius_m=1"])
    config.load(PAPER, overrides=["obstacles.0.path.start_enu_m=[-34,-30,0]",
                                  "obstacles.0.radius_m=0.5"])    # 5.5 m: allowed


def test_minimal_config_flies_the_flight_set_and_paper_names_the_printed_forms():
    """A config that does not choose gets the C1 shape and the held inner band (the
    printed forms chatter at d_ij and let fast obstacles through); configs/paper.yaml
    keeps the paper's printed forms by naming them."""
    tree = {"geometry": {"comm_radius_m": 50, "min_separation_m": 5,
                         "obstacle_min_separation_m": 5, "obstacle_active_m": 15},
            "formation": {"desired_m": 30}, "vehicles": [{"id": 1, "start_enu_m": [0, 0, 0]}]}
    c = config.from_tree(tree)
    assert (c.controller.potential_shape, c.controller.inner_band) == ("c1", "hold_max")
    p = config.load(PAPER)
    assert (p.controller.potential_shape, p.controller.inner_band) == ("printed", "printed")


def test_unknown_case_and_missing_file():
    with pytest.raises(config.ConfigError, match="case 'nope' not defined"):
        config.load(PAPER, case="nope")
    with pytest.raises(config.ConfigError, match="no such file"):
        config.load("configs/does-not-exist.yaml")


def test_bad_yaml_is_file_line_column_problem(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("swarm: {name: a}\ngeometry: [1, 2\nfoo: 1\n")
    with pytest.raises(config.ConfigError) as exc:
        config.load(f)
    msg = str(exc.value)
    assert msg.startswith(f"{f}:3:4: not valid YAML: expected ',' or ']'"), msg
    assert "\n" not in msg and "unicode string" not in msg
