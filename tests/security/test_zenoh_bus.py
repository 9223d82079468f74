"""A secured swarm bus over real Zenoh sessions on 127.0.0.1: mutual TLS with the
swarm CA's certificates, Zenoh access control by certificate common name, and
the agent's own check of signed commands (docs/security.md)."""
from __future__ import annotations

import asyncio
import json
import time
from pathlib import Path

import pytest
import zenoh

from swarmctl.bus import codec, records
from swarmctl.bus.commands import request, request_command, serve_commands
from swarmctl.bus.session import (SessionSpec, cmd_key, free_tcp_port, local_endpoint,
                                  open_session, state_key)
from swarmctl.security import bus as SB
from swarmctl.security import keys as K
from swarmctl.security.signing import CommandSigner, CommandVerifier

SWARM = "sec"
WAIT_S = 10.0
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def keydir(tmp_path_factory):
    d = tmp_path_factory.mktemp("keys")
    K.init_dir(d, SWARM, [1, 2], ["alice"], ["bob"])
    return d


def open_as(keydir, ident, listen=(), connect=(), acl=True, mode="peer"):
    sec = SB.from_dir(keydir, ident, acl=acl)
    return open_session(SessionSpec(mode=mode, listen=tuple(listen), connect=tuple(connect),
                                    security=sec))


def wait_peers(*sessions, n=1):
    deadline = time.monotonic() + WAIT_S
    while any(len(list(s.info.peers_zid())) < n for s in sessions):
        assert time.monotonic() < deadline, "sessions did not connect"
        time.sleep(0.01)


async def request_once_served(session, key, payload, wait_s=WAIT_S):
    """``request`` until a queryable answers: connected peers do not mean the
    queryable's declaration has reached the operator yet (an empty, untimed-out
    outcome: nobody matched, so nothing was handled and resending is safe)."""
    deadline = time.monotonic() + wait_s
    while True:
        out = await request(session, key, payload, timeout_s=2.0)
        if out.replies or out.errors or out.timed_out or time.monotonic() > deadline:
            return out
        await asyncio.sleep(0.1)


def signer(keydir, ident):
    return CommandSigner.from_files(keydir / f"{ident}.pem", keydir / f"{ident}.key")


def verifier(keydir):
    return CommandVerifier.from_files(keydir / "ca.pem", keydir / K.ROSTER)


def test_without_a_swarm_certificate_nothing_connects(keydir, tmp_path):
    """Mutual TLS: a TLS-only listener takes no plain-TCP session, and a TLS client
    whose certificate comes from another CA fails the handshake; a member's
    certificate connects (the control)."""
    ep = local_endpoint(free_tcp_port())
    v1 = open_as(keydir, "vehicle-1", listen=[ep])
    try:
        plain = zenoh.Config()
        plain.insert_json5("mode", '"client"')
        plain.insert_json5("connect/endpoints", json.dumps([ep]))
        with pytest.raises(Exception):
            zenoh.open(plain).close()
        other = tmp_path / "other"
        K.init_dir(other, SWARM, [1], ["alice"])      # same names, another CA
        with pytest.raises(Exception):
            open_as(other, "operator-alice", connect=[ep], mode="client").close()
        assert list(v1.info.peers_zid()) == [] and list(v1.info.routers_zid()) == []
        op = open_as(keydir, "operator-alice", connect=[ep], mode="client")
        try:
            assert list(op.info.routers_zid()) or list(op.info.peers_zid())
        finally:
            op.close()
    finally:
        v1.close()


def test_a_vehicle_publishes_only_its_own_keys(keydir):
    """Access control: a state put by vehicle 2's certificate on vehicle 1's key is
    dropped by the receiving host; its own state gets through (the control), in
    order, so the spoof had its chance before the marker arrived."""
    ep = local_endpoint(free_tcp_port())
    rx = open_as(keydir, "observer-bob", listen=[ep])
    got: list[str] = []
    sub = rx.declare_subscriber(f"swarmctl/{SWARM}/vehicles/*/state",
                                lambda s: got.append(str(s.key_expr)))
    v2 = open_as(keydir, "vehicle-2", connect=[ep])
    try:
        wait_peers(rx, v2)
        data = codec.encode_vehicle_state(codec.VehicleState(2, 1, 0.0, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0)))
        deadline = time.monotonic() + WAIT_S
        while state_key(SWARM, 2) not in got:       # subscription propagated
            assert time.monotonic() < deadline
            v2.put(state_key(SWARM, 2), data)
            time.sleep(0.01)
        for _ in range(5):
            v2.put(state_key(SWARM, 1), data)
        got.clear()
        v2.put(state_key(SWARM, 2), data)
        while state_key(SWARM, 2) not in got:
            assert time.monotonic() < deadline
            time.sleep(0.01)
        assert state_key(SWARM, 1) not in got
    finally:
        sub.undeclare()
        v2.close()
        rx.close()


async def _serve_and_ask(keydir, senders, agent_acl=True, agent_verifier=True):
    """Vehicle 1 serves commands; each sender (identity, signed?) sends `stop`."""
    ep = local_endpoint(free_tcp_port())
    agent = await asyncio.to_thread(open_as, keydir, "vehicle-1", [ep], (), agent_acl)
    handled = []

    def handler(req):
        handled.append(req.sender)
        return records.CommandReply(True, "stopping")

    out = {}
    try:
        async with serve_commands(agent, SWARM, handler, target=1,
                                  verifier=verifier(keydir) if agent_verifier else None):
            for ident, signed in senders:
                s = await asyncio.to_thread(open_as, keydir, ident, (), [ep])
                try:
                    await asyncio.to_thread(wait_peers, s)
                    out[ident, signed] = await request_command(
                        s, SWARM, 1, "stop", {"hold_s": 1.0}, timeout_s=1.0,
                        signer=signer(keydir, ident) if signed else None)
                finally:
                    s.close()
    finally:
        agent.close()
    return out, handled


def test_only_an_operator_stops_a_vehicle(keydir):
    """Access control + signature: `stop` from vehicle 2's or observer bob's
    certificate never reaches vehicle 1's handler (no reply at all: the query is
    refused by the agent's host); operator alice's is accepted and the agent sees
    her verified identity as the sender."""
    out, handled = asyncio.run(asyncio.wait_for(_serve_and_ask(
        keydir, [("vehicle-2", True), ("observer-bob", True), ("operator-alice", True)]), 30))
    assert not out["vehicle-2", True].replies and not out["observer-bob", True].replies
    assert out["operator-alice", True].accepted
    assert handled == ["operator-alice"]


def test_the_agent_refuses_unsigned_and_non_operator_commands_itself(keydir):
    """The second lock, with the agent's host access control off (a router or host
    that forwards what it should not): unsigned `stop` and `stop` signed by a
    vehicle's key are refused with the reason; the operator's still works."""
    out, handled = asyncio.run(asyncio.wait_for(_serve_and_ask(
        keydir, [("operator-alice", False), ("vehicle-2", True), ("operator-alice", True)],
        agent_acl=False), 30))
    unsigned, by_vehicle = out["operator-alice", False], out["vehicle-2", True]
    assert unsigned.replies and not unsigned.accepted and "unsigned" in unsigned.replies[0].reason
    assert by_vehicle.replies and not by_vehicle.accepted
    assert "vehicle-2 may not send commands" in by_vehicle.replies[0].reason
    assert out["operator-alice", True].accepted and handled == ["operator-alice"]


def test_a_revoked_operator_is_shut_out_by_the_hosts_with_the_new_roster(tmp_path):
    """Revocation is the roster: once `keys revoke` drops operator bob and the agent's
    host has the new swarm.json, bob's certificate (still CA-signed) gets no command
    through, while alice's still does."""
    d = tmp_path / "keys"
    K.init_dir(d, SWARM, [1], ["alice", "bob"])
    host = tmp_path / "bob"                          # bob's host keeps its files
    host.mkdir()
    for name in ("ca.pem", K.ROSTER, "operator-bob.pem", "operator-bob.key"):
        (host / name).write_bytes((d / name).read_bytes())
    bob, bob_signer = SB.from_dir(host, "operator-bob"), signer(host, "operator-bob")
    K.revoke(d, "operator-bob")

    async def go():
        ep = local_endpoint(free_tcp_port())
        agent = await asyncio.to_thread(open_as, d, "vehicle-1", [ep])
        handled = []

        def handler(req):
            handled.append(req.sender)
            return records.CommandReply(True, "stopping")
        out = {}
        try:
            async with serve_commands(agent, SWARM, handler, target=1, verifier=verifier(d)):
                for name, sec, sig in (("bob", bob, bob_signer),
                                       ("alice", SB.from_dir(d, "operator-alice"),
                                        signer(d, "operator-alice"))):
                    s = await asyncio.to_thread(open_session, SessionSpec(connect=(ep,),
                                                                          security=sec))
                    try:
                        await asyncio.to_thread(wait_peers, s)
                        out[name] = await request_command(s, SWARM, 1, "stop", {}, timeout_s=1.0,
                                                          signer=sig)
                    finally:
                        s.close()
        finally:
            agent.close()
        return out, handled
    out, handled = asyncio.run(asyncio.wait_for(go(), 30))
    assert not out["bob"].accepted and out["alice"].accepted and handled == ["operator-alice"]


def test_through_a_secured_router_the_same_rules_hold(tmp_path):
    """Multi-host layout: every session is a client of one router (identity router-gcs).
    The members trust what the router forwards, so the router's own access control
    is what filters: vehicle 2's spoof of vehicle 1's state is not forwarded, its
    `stop` never reaches vehicle 1, operator alice's does."""
    d = tmp_path / "keys"
    K.init_dir(d, SWARM, [1, 2], ["alice"], ["bob"], routers=["gcs"])
    ep = local_endpoint(free_tcp_port())

    async def go():
        router = await asyncio.to_thread(open_as, d, "router-gcs", [ep], (), True, "router")
        clients = {}
        got: list[str] = []
        handled = []
        try:
            for ident in ("vehicle-1", "vehicle-2", "observer-bob", "operator-alice"):
                clients[ident] = await asyncio.to_thread(open_as, d, ident, (), [ep], True,
                                                         "client")
            sub = clients["observer-bob"].declare_subscriber(
                f"swarmctl/{SWARM}/vehicles/*/state", lambda s: got.append(str(s.key_expr)))
            data = codec.encode_vehicle_state(codec.VehicleState(2, 1, 0.0, (0.0, 0.0, 5.0),
                                                                 (0.0, 0.0, 0.0)))
            v2 = clients["vehicle-2"]
            deadline = time.monotonic() + WAIT_S
            while state_key(SWARM, 2) not in got:
                assert time.monotonic() < deadline, "vehicle 2's own state never arrived"
                v2.put(state_key(SWARM, 2), data)
                await asyncio.sleep(0.01)
            for _ in range(5):
                v2.put(state_key(SWARM, 1), data)
            got.clear()
            v2.put(state_key(SWARM, 2), data)
            while state_key(SWARM, 2) not in got:
                assert time.monotonic() < deadline
                await asyncio.sleep(0.01)
            assert state_key(SWARM, 1) not in got
            sub.undeclare()

            def handler(req):
                handled.append(req.sender)
                return records.CommandReply(True, "stopping")
            async with serve_commands(clients["vehicle-1"], SWARM, handler, target=1,
                                      verifier=verifier(d)):
                out = {}
                for ident in ("operator-alice", "vehicle-2"):   # alice first: declared by then
                    deadline = time.monotonic() + WAIT_S
                    while True:     # until the queryable's declaration crossed the router
                        out[ident] = await request_command(
                            clients[ident], SWARM, 1, "stop", {}, timeout_s=1.0,
                            signer=signer(d, ident))
                        if out[ident].replies or ident == "vehicle-2" or \
                                time.monotonic() > deadline:
                            break
                        await asyncio.sleep(0.05)
        finally:
            for s in clients.values():
                s.close()
            router.close()
        return out, handled
    out, handled = asyncio.run(asyncio.wait_for(go(), 40))
    assert not out["vehicle-2"].replies
    assert out["operator-alice"].accepted and handled == ["operator-alice"]


def test_the_agents_events_record_the_verified_sender(tmp_path):
    """A real Agent's command handling over a secured session: the event of an
    operator's `hold` names operator-alice (the signature's identity), not the
    sender name the request's JSON claims."""
    from swarmctl import config
    from swarmctl.agent.agent import Agent, AgentOptions
    from swarmctl.agent.commands import handle_command
    cfg = config.load(ROOT / "configs/paper.yaml")
    d = tmp_path / "keys"
    K.init_dir(d, cfg.swarm.name, cfg.vehicle_ids, ["alice"])
    swarm = cfg.swarm.name

    async def go():
        ep = local_endpoint(free_tcp_port())
        sess = await asyncio.to_thread(open_as, d, "vehicle-1", [ep])
        agent = Agent(cfg, 1, sess, AgentOptions("udpin:127.0.0.1:9"))
        op = await asyncio.to_thread(open_as, d, "operator-alice", (), [ep])
        try:
            async with serve_commands(sess, swarm, lambda r: handle_command(agent, r), target=1,
                                      verifier=verifier(d)):
                await asyncio.to_thread(wait_peers, op)
                key = cmd_key(swarm, 1, "hold")
                body = records.encode_command(records.CommandRequest("hold", "r1", {},
                                                                 sender="operator-bob"))
                signed = signer(d, "operator-alice").sign(key, body)
                return agent, await request_once_served(op, key, signed)
        finally:
            op.close()
            sess.close()
    agent, out = asyncio.run(asyncio.wait_for(go(), 30))
    assert out.replies                       # refused: hold does not apply before take-off
    texts = [e["text"] for e in agent.events if e["kind"] == "command"]
    assert len(texts) == 1 and "hold" in texts[0] and "from operator-alice" in texts[0], texts
