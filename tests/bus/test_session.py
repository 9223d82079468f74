"""Key builders, config builder, router mode, status/health monitor."""
from __future__ import annotations

import json

import pytest

from swarmctl.bus import codec, records, session as S
from swarmctl.bus.filters import NeighbourParams
from swarmctl.bus.monitor import HealthPublisher, StatusBoard
from swarmctl.bus.neighbours import NeighbourBus

from _bus_helpers import run, until


def test_keys_and_parse_round_trip():
    assert S.state_key("s1", 3) == "swarmctl/s1/vehicles/3/state"
    assert S.status_key("s1", 3) == "swarmctl/s1/vehicles/3/status"
    assert S.obstacle_key("s1", "tower-1") == "swarmctl/s1/obstacles/tower-1"
    assert S.health_key("s1") == "swarmctl/s1/health"
    assert S.cmd_key("s1", 3, "land") == "swarmctl/s1/cmd/3/land"
    assert S.cmd_key("s1", "*", "land") == "swarmctl/s1/cmd/*/land"
    assert S.all_states_key("s1") == "swarmctl/s1/vehicles/*/state"
    assert S.parse_key(S.state_key("s1", 3)) == S.ParsedKey("s1", "state", "3")
    assert S.parse_key(S.obstacle_key("s1", "o")) == S.ParsedKey("s1", "obstacle", "o")
    assert S.parse_key(S.cmd_key("s1", 3, "land")) == S.ParsedKey("s1", "cmd", "3", "land")
    assert S.parse_key(S.health_key("s1")).kind == "health"
    for bad in ("swarmctl/s1/vehicles/-3/state", "swarmctl/s1/vehicles/3", "x/s1/health",
                "swarmctl/s1/obstacles/a/b", "swarmctl/s*/health"):
        assert S.parse_key(bad) is None
    for bad_name in ("a/b", "*", "", "x" * 65, "a b"):
        with pytest.raises(ValueError):
            S.health_key(bad_name)


def test_config_is_closed_by_default():
    spec = S.local_peer_spec(7451, [7452], router="tcp/10.0.0.1:7447")
    c = S.make_config(spec)
    assert json.loads(c.get_json("mode")) == "peer"
    assert json.loads(c.get_json("scouting/multicast/enabled")) is False
    assert json.loads(c.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7451"]
    assert json.loads(c.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7452",
                                                           "tcp/10.0.0.1:7447"]
    with pytest.raises(ValueError):
        S.make_config(S.SessionSpec(mode="client"))
    with pytest.raises(ValueError):
        S.make_config(S.SessionSpec(mode="bogus"))


def test_clients_route_through_python_router():
    port = S.free_tcp_port()
    router = S.run_router([S.local_endpoint(port)])
    spec = S.SessionSpec(mode="client", router=S.local_endpoint(port))
    a, b = S.open_session(spec), S.open_session(spec)
    try:
        async def main():
            p = NeighbourParams(100.0, 100.0)
            async with NeighbourBus(a, "rt1", 1, p) as bus_a, NeighbourBus(b, "rt1", 2, p) as bus_b:
                bus_a.set_own_position((0.0, 0.0, 0.0))
                t = [0.0]

                def pub():
                    t[0] += 0.01
                    bus_b.publish_own(t[0], (1.0, 2.0, 3.0), (0.0, 0.0, 0.0))

                await until(lambda: 2 in bus_a.neighbours(), action=pub)
                assert a.info.peers_zid() == [] and len(a.info.routers_zid()) == 1

        run(main())
    finally:
        for s in (a, b, router):
            s.close()


def test_status_board_keeps_latest_and_drops_spoofed(mesh3):
    a, b, _ = mesh3

    async def main():
        async with StatusBoard(a, "mon1") as board, \
                NeighbourBus(b, "mon1", 5, NeighbourParams(10.0, 10.0)) as bus:
            hp = HealthPublisher(b, "mon1")
            try:
                def pub():
                    bus.publish_status(records.VehicleStatus(5, "flying", 1.0, "sim", "OFFBOARD", True))
                    hp.publish(records.SwarmHealth(1.0, 3, 3, 0.7))

                await until(lambda: 5 in board.statuses and board.health is not None, action=pub)
                assert board.statuses[5][0].mode == "OFFBOARD"
                assert board.health[0].lambda2 == 0.7
                spoof = records.encode_status(records.VehicleStatus(6, "idle", 1.0))
                assert board.ingest(S.status_key("mon1", 5), spoof) == codec.DropReason.ID_MISMATCH
                assert board.ingest(S.status_key("mon1", 5), b"{") == codec.DropReason.BAD_JSON
                assert board.statuses[5][0].vehicle_id == 5
            finally:
                hp.close()

    run(main())
