"""Routers connected to each other (`run_router(connect=...)`, the router's
`--connect`): the backbone of a multi-host swarm, one router per host or LAN
(docs/deploy.md). Real Zenoh sessions on 127.0.0.1, free ports.

- a vehicle's state published by a client of router A reaches a client of
  router B only through the A-B router link: without `connect` the two routers
  are islands and nothing arrives (the control);
- with the swarm's keys the router link is mutual TLS between two `router-*`
  identities, and the same state crosses it under access control.
"""
from __future__ import annotations

import time

import pytest

from swarmctl.bus.session import (SessionSpec, free_tcp_port, local_endpoint, open_session,
                                  run_router, state_key)
from swarmctl.security import bus as SB
from swarmctl.security import keys as K

SWARM = "chain"
WAIT_S = 10.0


def _heard(connect_b: bool, security=None) -> bool:
    """A client of router A puts vehicle 1's state; does a client of router B get it?"""
    ep_a, ep_b = local_endpoint(free_tcp_port()), local_endpoint(free_tcp_port())
    sec = security or {}
    ra = run_router([ep_a], security=sec.get("router-a"))
    rb = run_router([ep_b], security=sec.get("router-b"), connect=[ep_a] if connect_b else [])
    pub = open_session(SessionSpec(mode="client", connect=(ep_a,), security=sec.get("vehicle-1")))
    sub = open_session(SessionSpec(mode="client", connect=(ep_b,), security=sec.get("vehicle-2")))
    got = []
    try:
        s = sub.declare_subscriber(state_key(SWARM, 1), lambda sample: got.append(sample))
        deadline = time.monotonic() + (WAIT_S if connect_b else 2.0)
        while not got and time.monotonic() < deadline:
            pub.put(state_key(SWARM, 1), b"x")
            time.sleep(0.05)
        s.undeclare()
        return bool(got)
    finally:
        for sess in (sub, pub, rb, ra):
            sess.close()


def test_a_state_crosses_two_routers_only_over_their_link():
    assert _heard(connect_b=True)
    assert not _heard(connect_b=False)


@pytest.fixture(scope="module")
def keydir(tmp_path_factory):
    d = tmp_path_factory.mktemp("keys")
    K.init_dir(d, SWARM, [1, 2], ["alice"], routers=["a", "b"])
    return d


def test_secured_routers_link_over_mutual_tls(keydir):
    sec = {ident: SB.from_dir(keydir, ident) for ident in
           ("router-a", "router-b", "vehicle-1", "vehicle-2")}
    assert _heard(connect_b=True, security=sec)
