"""Zenoh session configuration (and a re-export of the bus key builders).

Defaults are deliberately closed: peer mode, multicast scouting OFF, explicit
``tcp/127.0.0.1:PORT`` endpoints.  A swarm on one host is a set of peers that
listen on their own port and connect to (some of) the others; Zenoh's gossip
scouting (on by default, it runs over the established links, not multicast)
then meshes the peers.  For multi-host swarms point every session at a router
(``SessionSpec.router``): a Python session in ``"router"`` mode is enough
(``run_router`` / ``python -m swarmctl.bus.session --listen tcp/0.0.0.0:7447``);
no ``zenohd`` binary is needed.

Key builders live in ``swarmctl.bus.keys`` (re-exported here).
"""
from __future__ import annotations

import argparse
import json
import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable

if TYPE_CHECKING:                      # the annotation only (security builds on the bus)
    from ..security.bus import SecuritySpec

import zenoh

from ..ports import free_tcp_port  # noqa: F401  (re-exported)
from .keys import (ROOT, ParsedKey, all_obstacles_key, all_states_key,  # noqa: F401
                   all_cell_states_key, all_status_key, cell_state_key, cell_states_key,
                   cmd_key, every_state_key,
                   health_key, obstacle_key, parse_key, state_key, status_key, target_cmd_key)


# ---------------------------------------------------------------- config
def local_endpoint(port: int, host: str = "127.0.0.1") -> str:
    """``tcp/<host>:<port>`` locator."""
    return f"tcp/{host}:{int(port)}"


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
    security: "SecuritySpec | None" = None   # mutual TLS + access control (docs/security.md)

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
    listen, connect = list(spec.listen), list(spec.connect_endpoints())
    c.insert_json5("mode", json.dumps(spec.mode))
    if spec.security is not None:   # TLS only: a tcp/ locator is carried over tls/
        listen, connect = [_tls(e) for e in listen], [_tls(e) for e in connect]
        c.insert_json5("transport/link/protocols", json.dumps(["tls"]))
        c.insert_json5("transport/link/tls", json.dumps(spec.security.tls_config()))
        acl = spec.security.access_control()
        if acl is not None:
            c.insert_json5("access_control", json.dumps(acl))
    c.insert_json5("scouting/multicast/enabled", json.dumps(bool(spec.multicast_scouting)))
    c.insert_json5("scouting/gossip/enabled", json.dumps(bool(spec.gossip_scouting)))
    if spec.mode != "client":
        c.insert_json5("listen/endpoints", json.dumps(listen))
    c.insert_json5("connect/endpoints", json.dumps(connect))
    return c


def _tls(endpoint: str) -> str:
    return "tls/" + endpoint[4:] if endpoint.startswith("tcp/") else endpoint


def open_session(spec: SessionSpec) -> zenoh.Session:
    """Open a Zenoh session for ``spec`` (blocking; wrap in ``asyncio.to_thread``
    from async code).  Close it with ``session.close()``."""
    return zenoh.open(make_config(spec))


def run_router(listen: Iterable[str], stop: threading.Event | None = None,
               security=None, connect: Iterable[str] = ()) -> zenoh.Session:
    """Open a session in router mode listening on ``listen`` and connecting to
    the routers at ``connect`` (one per other host or LAN of a multi-host swarm;
    Zenoh retries them until they answer), ``security``: a ``SecuritySpec`` of a
    ``router-*`` identity for a secured swarm.

    Returns the session (close it to stop routing).  With ``stop`` given,
    blocks until it is set, then closes the session and returns it.
    """
    sess = open_session(SessionSpec(mode="router", listen=tuple(listen), connect=tuple(connect),
                                    security=security))
    if stop is not None:
        try:
            stop.wait()
        finally:
            sess.close()
    return sess


def main(argv: list[str] | None = None) -> int:
    """``python -m swarmctl.bus.session --listen tcp/0.0.0.0:7447 [--connect tcp/OTHER:7447]``:
    a router (SIGTERM or Ctrl-C stops it)."""
    ap = argparse.ArgumentParser(description="swarmctl Zenoh router (Python session in router mode)")
    ap.add_argument("--listen", action="append", default=[],
                    help="locator to listen on (repeatable), default tcp/0.0.0.0:7447")
    ap.add_argument("--connect", action="append", default=[], metavar="LOCATOR",
                    help="another router to connect to, e.g. tcp/10.0.2.1:7447 (repeatable; "
                         "retried until it answers)")
    ap.add_argument("--keys", metavar="DIR", help="key directory of a secured swarm (mutual TLS "
                                                  "and access control; docs/security.md)")
    ap.add_argument("--identity", metavar="NAME", help="the router's identity, e.g. router-gcs "
                                                       "(default: the only router key in DIR)")
    args = ap.parse_args(argv)
    listen = args.listen or ["tcp/0.0.0.0:7447"]
    from ..security.keys import KeyError_
    from ..security.setup import resolve, warn_unsecured
    try:
        secured = resolve(args.keys, args.identity, ("router",)) if args.keys else None
    except KeyError_ as exc:
        ap.error(str(exc))
    warn_unsecured("router", listen + args.connect, secured)
    stop = threading.Event()
    try:
        run_router(listen, stop, secured.spec if secured else None, args.connect)
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
