"""Zenoh session configuration and the bus key expressions.

Defaults are deliberately closed: peer mode, multicast scouting OFF, explicit
``tcp/127.0.0.1:PORT`` endpoints.  A swarm on one host is a set of peers that
listen on their own port and connect to (some of) the others; Zenoh's gossip
scouting (on by default, it runs over the established links, not multicast)
then meshes the peers.  For multi-host swarms point every session at a router
(``SessionSpec.router``): a Python session in ``"router"`` mode is enough
(``run_router`` / ``python -m swarmctl.bus.session --listen tcp/0.0.0.0:7447``);
no ``zenohd`` binary is needed.

Key space (one builder per key; ids and swarm names are ``[A-Za-z0-9_-]+``)::

    swarmctl/<swarm>/vehicles/<id>/state     binary VehicleState
    swarmctl/<swarm>/vehicles/<id>/status    JSON VehicleStatus
    swarmctl/<swarm>/obstacles/<id>          binary ObstacleState
    swarmctl/<swarm>/health                  JSON SwarmHealth
    swarmctl/<swarm>/cmd/<target>/<command>  queryable: CommandRequest -> CommandReply
"""
from __future__ import annotations

import argparse
import json
import re
import socket
import threading
from dataclasses import dataclass
from typing import Iterable

import zenoh

ROOT = "swarmctl"
_NAME_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def _name(x: object, what: str) -> str:
    s = str(x)
    if not _NAME_RE.match(s):
        raise ValueError(f"{what} {s!r} is not a key-safe name [A-Za-z0-9_-]{{1,64}}")
    return s


# ------------------------------------------------------------------ keys
def state_key(swarm: str, vehicle_id: int) -> str:
    """Key of vehicle ``vehicle_id``'s binary state."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/vehicles/{_name(int(vehicle_id), 'id')}/state"


def status_key(swarm: str, vehicle_id: int) -> str:
    """Key of vehicle ``vehicle_id``'s JSON status."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/vehicles/{_name(int(vehicle_id), 'id')}/status"


def obstacle_key(swarm: str, obstacle_id: str) -> str:
    """Key of obstacle ``obstacle_id``'s binary state."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/obstacles/{_name(obstacle_id, 'obstacle id')}"


def health_key(swarm: str) -> str:
    """Key of the swarm-level health line."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/health"


def cmd_key(swarm: str, target: int | str, command: str) -> str:
    """Key of a command; ``target`` is a vehicle id, ``"*"`` for every agent."""
    t = "*" if target == "*" else _name(target, "target")
    return f"{ROOT}/{_name(swarm, 'swarm')}/cmd/{t}/{_name(command, 'command')}"


def all_states_key(swarm: str) -> str:
    """Key expression matching every vehicle state of the swarm."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/vehicles/*/state"


def all_status_key(swarm: str) -> str:
    """Key expression matching every vehicle status of the swarm."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/vehicles/*/status"


def all_obstacles_key(swarm: str) -> str:
    """Key expression matching every obstacle of the swarm."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/obstacles/*"


def target_cmd_key(swarm: str, target: int | str) -> str:
    """Key expression an agent's command queryable serves (any command)."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/cmd/{_name(target, 'target')}/*"


@dataclass(frozen=True)
class ParsedKey:
    """A concrete bus key split into its parts (``kind`` in state, status,
    obstacle, health, cmd)."""

    swarm: str
    kind: str
    ident: str = ""
    command: str = ""


def parse_key(key: str) -> ParsedKey | None:
    """Parse a concrete key; ``None`` when it is not one of ours."""
    parts = str(key).split("/")
    if len(parts) < 3 or parts[0] != ROOT or not _NAME_RE.match(parts[1]):
        return None
    swarm, rest = parts[1], parts[2:]
    if len(rest) == 3 and rest[0] == "vehicles" and rest[2] in ("state", "status"):
        if rest[1].isdigit() and len(rest[1]) <= 10:
            return ParsedKey(swarm, rest[2], rest[1])
        return None
    if len(rest) == 2 and rest[0] == "obstacles" and _NAME_RE.match(rest[1]):
        return ParsedKey(swarm, "obstacle", rest[1])
    if rest == ["health"]:
        return ParsedKey(swarm, "health")
    if len(rest) == 3 and rest[0] == "cmd" and all(_NAME_RE.match(r) for r in rest[1:]):
        return ParsedKey(swarm, "cmd", rest[1], rest[2])
    return None


# ---------------------------------------------------------------- config
def local_endpoint(port: int, host: str = "127.0.0.1") -> str:
    """``tcp/<host>:<port>`` locator."""
    return f"tcp/{host}:{int(port)}"


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port free right now on ``host`` (racy by nature; fine for tests)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


@dataclass(frozen=True)
class SessionSpec:
    """What a bus session listens on and connects to.

    ``mode``: ``"peer"`` (default), ``"client"`` (needs ``router``) or
    ``"router"``.  ``router``: optional router locator, appended to
    ``connect``.  Multicast scouting stays off unless asked for.
    """

    mode: str = "peer"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    router: str | None = None
    multicast_scouting: bool = False
    gossip_scouting: bool = True

    def connect_endpoints(self) -> tuple[str, ...]:
        eps = tuple(self.connect)
        if self.router and self.router not in eps:
            eps = eps + (self.router,)
        return eps


def local_peer_spec(listen_port: int, connect_ports: Iterable[int] = (),
                    router: str | None = None) -> SessionSpec:
    """Peer on ``tcp/127.0.0.1:listen_port`` connecting to local ports."""
    return SessionSpec(listen=(local_endpoint(listen_port),),
                       connect=tuple(local_endpoint(p) for p in connect_ports), router=router)


def make_config(spec: SessionSpec) -> zenoh.Config:
    """Translate ``spec`` into a ``zenoh.Config`` (values inserted as JSON5)."""
    if spec.mode not in ("peer", "client", "router"):
        raise ValueError(f"mode must be peer, client or router, not {spec.mode!r}")
    if spec.mode == "client" and not spec.connect_endpoints():
        raise ValueError("client mode needs a router (or connect endpoints)")
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(spec.mode))
    c.insert_json5("scouting/multicast/enabled", json.dumps(bool(spec.multicast_scouting)))
    c.insert_json5("scouting/gossip/enabled", json.dumps(bool(spec.gossip_scouting)))
    if spec.mode != "client":
        c.insert_json5("listen/endpoints", json.dumps(list(spec.listen)))
    c.insert_json5("connect/endpoints", json.dumps(list(spec.connect_endpoints())))
    return c


def open_session(spec: SessionSpec) -> zenoh.Session:
    """Open a Zenoh session for ``spec`` (blocking; wrap in ``asyncio.to_thread``
    from async code).  Close it with ``session.close()``."""
    return zenoh.open(make_config(spec))


def run_router(listen: Iterable[str], stop: threading.Event | None = None) -> zenoh.Session:
    """Open a session in router mode listening on ``listen``.

    Returns the session (close it to stop routing).  With ``stop`` given,
    blocks until it is set, then closes the session and returns it.
    """
    sess = open_session(SessionSpec(mode="router", listen=tuple(listen)))
    if stop is not None:
        try:
            stop.wait()
        finally:
            sess.close()
    return sess


def main(argv: list[str] | None = None) -> int:
    """``python -m swarmctl.bus.session --listen tcp/0.0.0.0:7447``: a router."""
    ap = argparse.ArgumentParser(description="swarmctl Zenoh router (Python session in router mode)")
    ap.add_argument("--listen", action="append", default=[],
                    help="locator to listen on (repeatable), default tcp/0.0.0.0:7447")
    args = ap.parse_args(argv)
    stop = threading.Event()
    try:
        run_router(args.listen or ["tcp/0.0.0.0:7447"], stop)
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
