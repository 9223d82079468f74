"""Names on the bus are checked whole: a regular expression's ``$`` also matches before a
final newline, so an id ``"ok\\n"`` passed every check written with ``re.match``; it must
be refused everywhere an id or a name is validated (keys, obstacle states on the wire,
command arguments, JSON records)."""
import pytest

from swarmctl.bus import codec, keys
from swarmctl.bus.commands import CommandArgsError, check_args


def _ob(oid: str) -> codec.ObstacleState:
    return codec.ObstacleState(obstacle_id=oid, seq=1, t_s=0.0, position_enu_m=(0, 0, 0),
                               velocity_enu_mps=(0, 0, 0), radius_m=0.0)


@pytest.mark.parametrize("name", ["alpha\n", "alpha\r\n", "\nalpha"])
def test_a_key_name_with_a_newline_is_refused(name):
    with pytest.raises(ValueError, match="key-safe"):
        keys.state_key(name, 1)
    with pytest.raises(ValueError, match="key-safe"):
        keys.obstacle_key("alpha", name)
    assert keys.state_key("alpha", 1) == "swarmctl/alpha/vehicles/1/state"


def test_an_obstacle_id_with_a_final_newline_does_not_go_on_the_wire():
    with pytest.raises(ValueError, match="obstacle id"):
        codec.encode_obstacle_state(_ob("box\n"))
    assert codec.decode_obstacle_state(codec.encode_obstacle_state(_ob("box"))).obstacle_id == "box"


def test_an_obstacle_id_with_a_final_newline_is_refused_by_the_command_check():
    with pytest.raises(CommandArgsError, match="obstacle id"):
        check_args("obstacle_remove", {"id": "box\n"})
    check_args("obstacle_remove", {"id": "box"})
