"""A refused identity is told why, in one line, by the real operator CLI against real Zenoh
TLS sessions with generated keys (security/admission.py): a certificate of another CA
(the TLS handshake), a revoked operator whose host still has the old roster (the swarm's
access control; the CLI cannot see why, it says what it saw and the likely reason), a
revoked operator on the issuing machine and one the run's OUT/zenoh.json lists as
revoked (both found before connecting). The controls: the same CLI with a current
identity hears the vehicle."""
from __future__ import annotations

import datetime as dt
import json
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from swarmctl.bus import records
from swarmctl.bus.records import VehicleStatus
from swarmctl.bus.session import SessionSpec, free_tcp_port, local_endpoint, open_session
from swarmctl.security import bus as SB
from swarmctl.security import keys as K
from swarmctl.security.admission import local_refusal, run_security_info

pytestmark = pytest.mark.integration
SWARM = "adm"
REPO = Path(__file__).resolve().parents[2]


class SecuredVehicle:
    """Vehicle 1's host: a TLS listener with vehicle-1's certificate and the roster of
    ``keys``, publishing vehicle 1's status line every 0.2 s (bounded: 300 s)."""

    def __init__(self, keys: Path):
        self.endpoint = local_endpoint(free_tcp_port())
        self.tls = "tls/" + self.endpoint.split("/", 1)[1]
        self.session = open_session(SessionSpec(listen=(self.endpoint,),
                                                security=SB.from_dir(keys, "vehicle-1")))
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._publish, daemon=True)
        self.thread.start()

    def _publish(self):
        st = VehicleStatus(1, "formation", 10.0, "px4", "OFFBOARD", True, 2, 0.0, 0.0,
                           position_enu_m=(0.0, 0.0, 10.0))
        for _ in range(1500):
            if self.stop.is_set():
                return
            self.session.put(f"swarmctl/{SWARM}/vehicles/1/status", records.encode_status(st))
            self.stop.wait(0.2)

    def close(self):
        self.stop.set()
        self.thread.join(5.0)
        self.session.close()


@pytest.fixture(scope="module")
def swarm(tmp_path_factory):
    """The swarm's keys (alice, bob; bob then revoked), bob's host with the files it had
    before the revocation, keys of another CA with the same names, and vehicle 1's host
    with the new roster."""
    base = tmp_path_factory.mktemp("adm")
    keys, bob, other = base / "keys", base / "bob", base / "other"
    K.init_dir(keys, SWARM, [1], ["alice", "bob"])
    bob.mkdir()
    for name in ("ca.pem", K.ROSTER, "operator-bob.pem", "operator-bob.key"):
        (bob / name).write_bytes((keys / name).read_bytes())
    K.revoke(keys, "operator-bob")
    K.init_dir(other, SWARM, [1], ["alice"])
    host = SecuredVehicle(keys)
    yield {"keys": keys, "bob": bob, "other": other, "host": host, "base": base}
    host.close()


def _cli(*args, timeout_s=60):
    r = subprocess.run([sys.executable, "-m", "swarmctl.cli.main", *args], capture_output=True,
                       text=True, timeout=timeout_s, cwd=REPO)
    assert "Traceback" not in r.stderr, r.stderr
    return r


def _one_line(r) -> str:
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, (r.returncode, r.stderr)
    assert lines[0].startswith("swarmctl: error: "), lines
    return lines[0]


def _status(swarm, keys, *extra):
    return _cli("status", "--swarm", SWARM, "--zenoh", swarm["host"].tls, "--keys", str(keys),
                "--timeout", "2", *extra)


def test_a_current_identity_hears_the_vehicle(swarm):
    r = _status(swarm, swarm["keys"], "--identity", "operator-alice")
    assert r.returncode == 0 and "formation" in r.stdout, r.stdout + r.stderr


def test_a_certificate_of_another_ca_is_a_refused_tls_handshake(swarm):
    line = _one_line(_status(swarm, swarm["other"]))
    assert f"swarm {SWARM}: TLS admission failed for operator-alice: the listener at " \
           f"{swarm['host'].tls} shows a certificate (vehicle-1.{SWARM}" in line, line
    assert f"not issued by your CA {swarm['other'] / 'ca.pem'}" in line
    assert "another swarm CA or CA generation" in line and "no vehicle status" not in line


def test_a_revoked_operator_with_the_old_roster_is_told_the_likely_reason(swarm):
    """Bob's host still admits bob; the swarm's access control does not. TLS admits his
    CA-signed certificate: the CLI is connected and hears nothing, and says so."""
    line = _one_line(_status(swarm, swarm["bob"]))
    assert f"connected over TLS to {swarm['host'].tls} as operator-bob" in line, line
    assert "the swarm's access control does not admit operator-bob (revoked or replaced" in line


def test_a_revoked_operator_on_the_issuing_machine_is_told_before_connecting(swarm):
    """`keys revoke` removed bob's key there: not 'no operator-bob.key'."""
    line = _one_line(_status(swarm, swarm["keys"], "--identity", "operator-bob"))
    assert f"--identity operator-bob: operator-bob is revoked in {swarm['keys'] / K.ROSTER}" \
        in line, line
    assert "`swarmctl keys add" in line


def test_the_runs_roster_tells_a_revoked_operator_or_another_ca_before_connecting(swarm):
    """A run announces its CA and revocations in OUT/zenoh.json: an operator's stale
    roster, or keys of another CA, are refused in one line without a session."""
    run = swarm["base"] / "run"
    run.mkdir(exist_ok=True)
    keys = swarm["keys"]
    (run / "zenoh.json").write_text(json.dumps({
        "swarm": SWARM, "connect": [swarm["host"].tls], "vehicles": [1],
        "security": run_security_info(str(keys / "ca.pem"), str(keys / K.ROSTER))}))
    line = _one_line(_cli("status", "--run-dir", str(run), "--keys", str(swarm["bob"]),
                          "--timeout", "2"))
    assert f"TLS admission would fail for operator-bob: operator-bob (operator-bob.{SWARM}) " \
           f"is revoked in the swarm's roster" in line, line
    line = _one_line(_cli("status", "--run-dir", str(run), "--keys", str(swarm["other"]),
                          "--timeout", "2"))
    assert "TLS admission would fail for operator-alice" in line and \
        "is not the swarm's CA" in line, line
    r = _cli("status", "--run-dir", str(run), "--keys", str(keys), "--identity",
             "operator-alice", "--timeout", "2")
    assert r.returncode == 0, r.stderr


def test_certificates_out_of_their_validity_are_refused_locally(swarm):
    spec = SB.from_dir(swarm["keys"], "operator-alice")
    later = K.now_utc() + dt.timedelta(days=400)
    assert "expired on" in local_refusal(spec, now=later)
    earlier = K.now_utc() - dt.timedelta(days=1)
    assert "is not valid before" in local_refusal(spec, now=earlier)
    assert local_refusal(spec) is None
