"""`formation goto | route | velocity` is refused, with the reason and the way out, while a
member of the formation cannot fly it (on hold, landing, landed, rejoining): with vehicle 1
on hold a goto was accepted by all three and the centroid moved 2.9 m of 35.

The CLI's precheck runs on the vehicles' status lines after discovery and before anything is
sent (``Connection.command``); here it runs on a stand-in status board, and nothing reaches
the bus when it refuses."""
from types import SimpleNamespace

import pytest

from swarmctl.bus import records
from swarmctl.bus.records import VehicleStatus
from swarmctl.cli import formation_motion as fm
from swarmctl.cli.errors import UsageError


def _board(**phases):
    """vehicle id -> phase (``v1="hold"``); every other field a flying vehicle's."""
    sts = {}
    for key, phase in phases.items():
        vid = int(key[1:])
        rejoining = []
        if phase.startswith("rejoining:"):
            phase, rejoining = "formation", [int(x) for x in phase.split(":")[1].split(",")]
        sts[vid] = (VehicleStatus(vid, phase, 10.0, position_enu_m=(float(vid), 0.0, 30.0),
                                  rejoining=rejoining), 0.0)
    return SimpleNamespace(swarm="s", statuses=sts)


def _run(monkeypatch, command, board, **extra):
    """Run the CLI's command with ``board``; returns the payload sent (None: nothing)."""
    sent = []

    def fake_send(args, cmd, payload, precheck=None):
        precheck(sorted(board.statuses), board)
        sent.append((cmd, payload))
        return 0
    monkeypatch.setattr(fm, "_send", fake_send)
    args = SimpleNamespace(speed=None, at=None, start_in="1", **extra)
    getattr(fm, f"cmd_formation_{command}")(args)
    return sent[0] if sent else None


def test_goto_while_a_member_is_on_hold_is_refused_with_the_way_out(monkeypatch):
    with pytest.raises(UsageError) as e:
        _run(monkeypatch, "goto", _board(v1="hold", v2="formation", v3="formation"),
             point="90,-37,-5")
    text = str(e.value)
    assert "formation goto refused (nothing sent)" in text
    assert "vehicle 1 is on hold: `swarmctl resume --vehicle 1` first" in text
    assert "vehicle 2" not in text


@pytest.mark.parametrize("command,extra", [
    ("route", {"waypoints": "10,0,30;20,0,30", "file": None, "loop": False}),
    ("velocity", {"velocity": "1,0,0", "duration": "5"}),
])
def test_route_and_velocity_are_refused_too(monkeypatch, command, extra):
    with pytest.raises(UsageError, match=f"formation {command} refused.*vehicle 3 is landed: "
                                         "`swarmctl takeoff --vehicle 3`"):
        _run(monkeypatch, command, _board(v1="formation", v2="formation", v3="landed"), **extra)


def test_every_blocker_is_named_and_a_flying_formation_is_not_refused(monkeypatch):
    why = fm.motion_blockers({vid: st for vid, (st, _) in
                              _board(v1="land", v2="rejoining:3", v3="hold").statuses.items()})
    assert len(why) == 3
    assert why[0].startswith("vehicle 1 is landing")
    assert why[1].startswith("vehicle 2 is rejoining (lost vehicle 3)")
    assert why[2].startswith("vehicle 3 is on hold")
    cmd, payload = _run(monkeypatch, "goto", _board(v1="formation", v2="formation", v3="ready"),
                        point="20,-37,0")
    assert cmd == "formation_goto" and payload["goal_m"] == [20.0, -37.0, 0.0]
    assert payload["from_m"] == pytest.approx([2.0, 0.0, 30.0])


def test_the_status_line_carries_the_neighbours_being_rejoined():
    st = VehicleStatus(2, "formation", 1.0, rejoining=[3])
    assert records.decode_status(records.encode_status(st)).rejoining == [3]
    assert records.decode_status(records.encode_status(VehicleStatus(2, "hold", 1.0))) \
        .rejoining == []
