"""Loading a config (swarmctl/config/loading.py): ``--set`` overrides and cases on the YAML
tree, the one-line refusals' exact text, and the checks that span fields (the paper's
Assumptions 1 and 2, holdable distances, homes, shapes) at both sides of each bound.
configs/paper.yaml: delta 5, Delta 50, eps 0.1, starts (-40,-30,0), (-15,-40,5), (0,-40,0)
(27.39, 41.23 and 15.81 m apart), the law as printed (safety mode paper)."""
from pathlib import Path

import pytest

from swarmctl import config
from swarmctl.config import ConfigError
from swarmctl.config.loading import _set_dotted, holdable_distances, parse_override

PAPER = str(Path(__file__).resolve().parents[1] / "configs" / "paper.yaml")


def _refused(*overrides, path=PAPER) -> str:
    with pytest.raises(ConfigError) as exc:
        config.load(path, overrides=["obstacles=[]", *overrides])
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def test_set_dotted_walks_sections_and_list_entries():
    tree = {"a": {"b": 1}, "v": [{"x": 1}, {"x": 2}], "n": 3}
    _set_dotted(tree, "a.c.d", 5)              # a missing section is made
    _set_dotted(tree, "v.1.x", 7)
    _set_dotted(tree, "v.0", {"x": 0})
    _set_dotted(tree, "top", True)
    assert tree == {"a": {"b": 1, "c": {"d": 5}}, "v": [{"x": 0}, {"x": 7}], "n": 3, "top": True}
    with pytest.raises(KeyError):
        _set_dotted(tree, "n.k", 1)            # a number where a section was expected
    with pytest.raises(KeyError):
        _set_dotted(tree, "n.k.j", 1)
    with pytest.raises(IndexError):
        _set_dotted(tree, "v.5.x", 1)


def test_parse_override_reads_the_value_as_yaml():
    assert parse_override(" a.b =[1, 2]") == ("a.b", [1, 2])
    assert parse_override("x=a=b") == ("x", "a=b")
    assert parse_override("flag=true") == ("flag", True)
    with pytest.raises(ConfigError, match=r"^--set 'nokey': expected key=value$"):
        parse_override("nokey")
    with pytest.raises(ConfigError) as exc:
        parse_override("a=[1, 2")
    assert str(exc.value).startswith("--set a: cannot parse value '[1, 2': ")
    assert "\n" not in str(exc.value)


def test_an_override_of_a_missing_field_is_named():
    assert _refused("vehicles.9.id=4").endswith("--set vehicles.9.id: no such field")
    assert _refused("swarm.name.x=4").endswith("--set swarm.name.x: no such field")


def test_top_level_must_be_a_mapping(tmp_path):
    f = tmp_path / "list.yaml"
    f.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match=r"top level must be a mapping$"):
        config.load(f)


def test_a_case_sets_its_keys_and_is_recorded():
    """configs/paper.yaml's cases; the default case when none is named; an unknown case
    lists the defined ones."""
    cfg = config.load(PAPER, case="comparison")
    assert cfg.case == "comparison" and cfg.controller.connectivity_preservation is False
    assert config.load(PAPER).case == "connectivity"
    with pytest.raises(ConfigError) as exc:
        config.load(PAPER, case="nope")
    assert str(exc.value) == (f"{PAPER}: case 'nope' not defined (cases: ['comparison', "
                              f"'connectivity'])")


def test_validation_errors_name_the_entry_by_its_id():
    """A short vector: 'expected 3 numbers'; an obstacle entry by its id; a value error
    without pydantic's prefix."""
    assert _refused("vehicles.1.start_enu_m=[1, 2]").endswith(
        "vehicles.1.start_enu_m (vehicle id 2): expected 3 numbers [x, y, z]")
    msg = _refused("obstacles=[{id: ob7, path: {type: constant, start_enu_m: [1, 2, 3], "
                   "velocity_enu_mps: [0, 0, .nan]}}]")
    assert msg.endswith("obstacles.0.path.constant.velocity_enu_mps.2 (obstacle id ob7): nan is "
                        "not a finite number"), msg
    msg = _refused("mission.max_height_m=1")
    assert msg.startswith(f"{PAPER}: mission: ") and "Value error" not in msg, msg


def test_holdable_distances_of_the_printed_law_and_of_the_barrier_layer():
    """Paper: (delta, Delta) = (5, 50), Assumption 2; cbf: (delta + eps + margin, Delta - eps
    - margin) = (5.4, 49.6); a mixed fleet's upper bound per pair."""
    lo, lo_name, hi, hi_name = holdable_distances(config.load(PAPER))
    assert (lo, lo_name, hi, hi_name) == (5.0, "delta (Assumption 2)", 50.0,
                                          "Delta (Assumption 2)")
    cbf = config.load(PAPER, overrides=["controller.safety.mode=cbf"])
    lo, lo_name, hi, hi_name = holdable_distances(cbf)
    assert lo == pytest.approx(5.4) and hi == pytest.approx(49.6)
    assert lo_name == "delta + eps + safety.margin_m, the closest the safety layer lets a pair come"
    assert hi_name == ("Delta - eps - safety.margin_m, the longest the safety layer lets an "
                       "initial edge get")
    _, _, hi, hi_name = holdable_distances(cbf, [50.0, 35.0])
    assert hi.tolist() == pytest.approx([49.6, 34.6]) and hi_name.startswith("Delta_ij - eps")
    _, _, hi, hi_name = holdable_distances(config.load(PAPER), [50.0, 35.0])
    assert hi.tolist() == [50.0, 35.0] and hi_name == "Delta_ij (Assumption 2)"


def test_starts_must_be_beyond_delta_plus_eps():
    """Vehicles 2 and 3 moved to 5.1 m apart (delta + eps): refused; 5.11 m kept."""
    msg = _refused("vehicles.2.start_enu_m=[-15,-40,-0.1]", "formation.desired_m=10",
                   "geometry.comm_radius_m=50")
    assert msg.endswith("vehicles: 2 and 3 start 5.10 m apart, inside min_separation_m + eps_m")
    config.load(PAPER, overrides=["obstacles=[]", "vehicles.2.start_enu_m=[-15,-40,-0.11]",
                                  "formation.desired_m=10"])


def test_desired_distances_within_the_holdable_band():
    """d_ij must be > delta (5) and, for linked pairs, < Delta (50): 5 and 50 are refused,
    5.01 and 49.99 kept (paper mode); the pair named by the ids."""
    assert _refused("formation.desired_m=5").endswith(
        "formation: d_1-2 = 5 m must be > 5 m = delta (Assumption 2)")
    assert _refused("formation.desired_m=50").endswith(
        "formation: d_1-2 = 50 m must be < 50 m = Delta (Assumption 2), for linked pairs")
    for d in (5.01, 49.99):
        config.load(PAPER, overrides=["obstacles=[]", f"formation.desired_m={d}"])
    # a pair that is not linked at the start may ask for more than Delta
    cfg = config.load(PAPER, overrides=["obstacles=[]", "vehicles.2.start_enu_m=[20,-40,0]",
                                        "formation.pairs={1-3: 70}"])
    assert cfg.formation.pairs == {"1-3": 70.0}


def test_the_initial_graph_must_be_connected():
    """Vehicle 3 moved 60 m from both others: no link to it (Assumption 1)."""
    msg = _refused("vehicles.2.start_enu_m=[30,20,0]")
    assert msg.endswith("vehicles: the initial graph (6) is not connected (Assumption 1); "
                        "comm_radius_m = 50.0 m")
    config.load(PAPER, overrides=["obstacles=[]", "vehicles=[{id: 1, start_enu_m: [0, 0, 0]}]"])


def test_obstacle_starts_clear_of_delta_o_measured_to_its_surface():
    """Vehicle 1 at (-40, -30, 0), delta_o 5: a waypoint obstacle starting 6 m away with a
    1 m radius is 5.00 m off (refused), 6.01 m away kept."""
    ob = ("obstacles=[{id: w1, radius_m: 1, path: {type: waypoints, speed_mps: 1, "
          "points_enu_m: [[%s, -30, 0], [0, 0, 0]]}}]")
    with pytest.raises(ConfigError) as exc:
        config.load(PAPER, overrides=[ob % -46])
    assert str(exc.value).endswith("obstacles: w1 starts 5.00 m from vehicle 1's start, inside "
                                   "obstacle_min_separation_m = 5.0 m (delta_o)")
    config.load(PAPER, overrides=[ob % -46.01])
    with pytest.raises(ConfigError, match="o9 starts 0.00 m from vehicle 1's start"):
        config.load(PAPER, overrides=["obstacles=[{id: o9, radius_m: 8, path: {type: constant, "
                                      "start_enu_m: [-40, -33, 0], velocity_enu_mps: [0, 0, 0]}}]"])


def test_beta_and_alpha4_cannot_both_be_zero():
    assert _refused("controller.beta_n=0", "controller.alpha4=0").endswith(
        "controller: beta_n and alpha4 cannot both be 0")
    config.load(PAPER, overrides=["controller.beta_n=0"])
    config.load(PAPER, overrides=["controller.alpha4=0"])


def test_homes_apart_on_the_ground_and_take_off_within_the_airframe():
    """Homes (E, N) 4.99 m apart (delta 5) refused naming the pair; 5 m kept; a take-off
    speed above max_speed_mps refused naming the vehicle."""
    homes = ["vehicles.0.home_enu_m=[0, 0]", "vehicles.1.home_enu_m=[4.99, 0]",
             "vehicles.2.home_enu_m=[20, 0]"]
    assert _refused(*homes).endswith(
        "vehicles: 1 and 2 have homes (home_enu_m) 4.99 m apart on the ground, less than "
        "geometry.min_separation_m (5 m)")
    config.load(PAPER, overrides=["obstacles=[]", homes[0], "vehicles.1.home_enu_m=[5, 0]",
                                  homes[2]])
    msg = _refused(*homes[:1], "mission.takeoff_climb_mps=6", "airframe.max_speed_mps=5")
    assert msg.endswith("mission: takeoff_speed_mps / takeoff_climb_mps above vehicle 1's "
                        "airframe max_speed_mps (5 m/s)")
    config.load(PAPER, overrides=["obstacles=[]", homes[0], "mission.takeoff_climb_mps=5",
                                  "airframe.max_speed_mps=5"])
    config.load(PAPER, overrides=["obstacles=[]", "mission.takeoff_climb_mps=6",
                                  "airframe.max_speed_mps=5"])       # no homes: no join


def test_a_shape_must_be_connected_and_held_by_initial_edges():
    """A line of 3 at 20 m spacing: slots 20 and 40 m apart, every pair linked at the start:
    kept. At 30 m the ends are 60 m apart in the shape, not < Delta, though linked at the
    start (refused: holding it would break the link); at 55 m no two slots are within Delta."""
    cfg = config.load(PAPER, overrides=["obstacles=[]",
                                        "formation.shape={type: line, spacing_m: 20}"])
    assert cfg.formation.shape.spacing_m == 20.0
    msg = _refused("formation.shape={type: line, spacing_m: 30}")
    assert msg.endswith("formation.shape (line, spacing 30 m): vehicles 1 and 3 start linked but "
                        "the shape puts them 60.00 m apart, not < 50 m = Delta (Assumption 2): "
                        "start them farther apart or change the shape"), msg
    msg = _refused("formation.shape={type: line, spacing_m: 55}")
    assert msg.endswith("formation.shape (line, spacing 55 m): its slots are not connected "
                        "within comm_radius_m = 50 m (the formed shape would lose its graph)"), msg
