"""Swarm ids past 250, MAVLink sysids per bridge, the port layout per swarm id.

Facts checked: MAVLink system ids are one byte (1..250 for vehicles here) and an
autopilot speaks only its own on its link (PX4 MAV_SYS_ID, ArduPilot SYSID_THISMAV);
the swarm id (1..65535) names the vehicle on the bus and picks its ports; within one
bridge process sysids are unique, across processes they repeat; bad ids, ranges and
port layouts are one line naming the field or flag.
"""
import argparse
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from bridge_helpers import run_for
from mavclient import Client
from sitl_bridge import Bridge, PortSpec, VehicleSpec
from sitl_bridge.cli import choose_ports, parse_id_ranges
from swarmctl import config, ports

REPO = Path(__file__).resolve().parents[2]
NO_PORTS = PortSpec(None, None, None)


def _cfg_file(tmp_path, vehicles) -> str:
    tree = yaml.safe_load((REPO / "configs" / "paper.yaml").read_text())
    for k, v in enumerate(vehicles):      # on a line 10 m apart: the initial graph is connected
        v.setdefault("start_enu_m", [10.0 * k, 0.0, 0.0])
    tree["vehicles"] = vehicles
    tree["obstacles"] = []
    p = tmp_path / "ids.yaml"
    p.write_text(yaml.safe_dump(tree))
    return str(p)


def _v(i, **kw):
    return {"id": i, **kw}


# --- config ------------------------------------------------------------------------
def test_sysid_is_the_id_up_to_250_then_derived_or_as_configured(tmp_path):
    cfg = config.load(_cfg_file(tmp_path, [_v(1), _v(250), _v(251), _v(500), _v(301, sysid=7)]))
    assert [v.mavlink_sysid for v in cfg.vehicles] == [1, 250, 1, 250, 7]
    assert cfg.vehicle_ids == [1, 250, 251, 500, 301]      # the swarm ids stay as given


@pytest.mark.parametrize("vehicle, field", [
    (_v(1, sysid=251), "sysid"),           # 251..255: ground stations and tools
    (_v(1, sysid=0), "sysid"),             # 0 is MAVLink broadcast
    (_v(65536), "id"),
])
def test_bad_ids_are_one_line_naming_the_field(tmp_path, vehicle, field):
    with pytest.raises(config.ConfigError) as e:
        config.load(_cfg_file(tmp_path, [vehicle]))
    text = str(e.value)
    assert f"vehicles.0.{field}" in text and "\n" not in text.strip(), text


# --- one bridge: sysids unique, on the wire --------------------------------------------
def test_one_bridge_refuses_a_repeated_sysid_naming_both_vehicles():
    specs = [VehicleSpec(id=1, ports=NO_PORTS), VehicleSpec(id=301, sysid=1, ports=NO_PORTS)]
    with pytest.raises(ValueError, match="vehicles 1 and 301 both have MAVLink sysid 1"):
        Bridge(specs)
    with pytest.raises(ValueError, match="vehicle 301: MAVLink sysid 301 is not in 1..250"):
        Bridge([VehicleSpec(id=301, ports=NO_PORTS)])
    Bridge([VehicleSpec(id=301, sysid=1, ports=NO_PORTS), VehicleSpec(id=302, sysid=2,
                                                                     ports=NO_PORTS)])


def test_vehicle_301_speaks_sysid_1_and_obeys_commands_to_sysid_1_only():
    bridge = Bridge([VehicleSpec(id=301, sysid=1, ports=NO_PORTS, ready_after_s=0.2)],
                    lockstep=True)
    c = Client(bridge.attach_memory_link(301), 1)
    run_for(bridge, 0.4)
    beats = c.of_type("HEARTBEAT")
    assert beats and {m.get_srcSystem() for m in c.inbox} == {1}
    c.command(400, 1.0, target=301 & 0xFF)     # the swarm id's low byte is not its sysid
    run_for(bridge, 0.1)
    assert c.last_ack(400) is None and not bridge.vehicle(301).armed
    c.arm()                                    # target_system 1
    run_for(bridge, 0.1)
    assert c.last_ack(400) == 0 and bridge.vehicle(301).armed
    assert set(bridge.truth()) == {301}        # truth and stats stay by swarm id


# --- the CLI: ranges, sysids, ports -------------------------------------------------
def test_id_ranges_parse_and_bad_ranges_are_argument_errors():
    assert parse_id_ranges("1-2,301-302") == {1, 2, 301, 302}
    assert parse_id_ranges("251-500") == set(range(251, 501))
    for bad in ("5-3", "0-2", "a", "1-70000", ""):
        with pytest.raises(argparse.ArgumentTypeError):
            parse_id_ranges(bad)


def _run_cli(*args):
    r = subprocess.run([sys.executable, "-m", "sitl_bridge.cli", *args], capture_output=True,
                       text=True, timeout=60, cwd=REPO)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    return r.returncode, lines


def test_cli_refuses_ids_not_in_the_config_and_repeated_sysids_in_one_line(tmp_path):
    path = _cfg_file(tmp_path, [_v(1), _v(2), _v(301, sysid=1), _v(302, sysid=2)])
    rc, lines = _run_cli(path, "--vehicles", "2-3,302", "--no-udp", "--no-tcp", "--duration", "1")
    assert rc == 2 and len(lines) == 1, lines
    assert lines[0] == (f"sitl-bridge: error: argument --vehicles: 3 not in {path} "
                        "(its vehicle ids: 1-2, 301-302)")
    rc, lines = _run_cli(path, "--no-udp", "--no-tcp", "--duration", "1")   # all in one bridge
    assert rc == 2 and len(lines) == 1, lines
    assert lines[0] == (f"sitl-bridge: error: {path}: vehicles: ids 1 and 301 both have "
                        "MAVLink sysid 1 in one bridge: give one another vehicles[].sysid or "
                        "serve them from separate bridges (sitl-bridge --vehicles)")


def test_swarmctl_run_one_bridge_refuses_repeated_sysids_in_one_line(tmp_path):
    """`swarmctl run` flies every vehicle through one in-process bridge."""
    path = _cfg_file(tmp_path, [_v(1), _v(251)])          # sysid 1 twice by default
    r = subprocess.run([sys.executable, "-m", "swarmctl.cli.main", "run", path, "--duration",
                        "1", "--out", str(tmp_path / "out")], capture_output=True, text=True,
                       timeout=60, cwd=REPO)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert "vehicles: ids 1 and 251 both have MAVLink sysid 1 in one bridge" in lines[0]


def _args(**kw):
    base = dict(udp_base=14540, udp_local_base=None, tcp_base=5760, no_udp=False, no_tcp=False)
    return argparse.Namespace(**{**base, **kw})


def test_default_local_ports_avoid_other_vehicles_udp_ports():
    # up to 40 vehicles PX4's layout holds: send from 14580 + i, to 14540 + i
    a = _args()
    assert choose_ports(a, list(range(1, 41)), list(range(1, 41))) is None
    assert a.udp_local_base == 14580
    # vehicle 41 listens on 14580 (its agent's udpin): vehicle 1 must not send from there;
    # also when vehicle 41 is served by another bridge process
    for served in (list(range(1, 42)), [1, 2]):
        a = _args()
        assert choose_ports(a, served, list(range(1, 42))) is None
        assert a.udp_local_base == 0             # free ports, said in the log
    a = _args(udp_local_base=14580)             # asked for explicitly: an error
    line = choose_ports(a, [1, 2], list(range(1, 42)))
    assert line.startswith("argument --udp-local-base: vehicle 1 would send from 14580, "
                           "vehicle 41's UDP port"), line


def test_port_layout_is_by_swarm_id_and_stays_below_65536():
    assert ports.vehicle_udp_port(301) == 14540 + 300
    assert ports.vehicle_tcp_port(500) == 5760 + 10 * 499
    assert PortSpec.ecosystem_defaults(302).udp_remote[1] == 14841
    line = ports.layout_problem([6000], [6000], 14540, 0, 5760)
    assert line == ("argument --tcp-base: 5760 + 59990 for vehicle 6000 is above 65535; "
                    "use a base of at most 5545")
