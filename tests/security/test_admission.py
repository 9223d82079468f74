"""Why a secured swarm does not admit an identity, found before or instead of a silence:
what a run announces of its CA and roster, the local checks of an identity's files,
and a TLS handshake of our own against listeners on loopback (free ports, threads
bounded in time) that admit, refuse or close."""
from __future__ import annotations

import datetime as dt
import hashlib
import socket
import ssl
import threading

import pytest
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization

from swarmctl.security import admission as A
from swarmctl.security import bus as SB
from swarmctl.security import keys as K


@pytest.fixture(scope="module")
def swarms(tmp_path_factory):
    """Two swarms of the same name and generation: the same CA common name, other keys."""
    base = tmp_path_factory.mktemp("adm")
    K.init_dir(base / "a", "demo", [1], ["alice", "bob"])
    K.init_dir(base / "b", "demo", [1], ["alice"])
    return base / "a", base / "b"


def spec_of(d, ident) -> SB.SecuritySpec:
    return SB.SecuritySpec(str(d / "ca.pem"), str(d / f"{ident}.pem"), str(d / f"{ident}.key"),
                           ident, "demo")


def test_the_ca_fingerprint_is_the_sha256_of_its_der(swarms):
    a, _ = swarms
    der = K.load_cert(a / "ca.pem").public_bytes(serialization.Encoding.DER)
    assert A.ca_fingerprint(str(a / "ca.pem")) == hashlib.sha256(der).hexdigest()


def test_a_run_announces_its_ca_and_the_common_names_it_revoked(swarms, tmp_path):
    a, _ = swarms
    info = A.run_security_info(str(a / "ca.pem"), str(a / K.ROSTER))
    assert info == {"ca_sha256": A.ca_fingerprint(str(a / "ca.pem")),
                    "ca_cn": "swarmctl-ca-g1.demo", "generation": 1, "revoked_cns": []}
    r = K.load_roster(a / K.ROSTER)
    r.revoked = [{"cn": "operator-zed.demo"}, {"cn": "operator-bob.demo"},
                 {"cn": "operator-zed.demo"}, {"ident": "x"}, {"cn": ""}]
    r.generation = 3
    (tmp_path / "r.json").write_text(r.to_json())
    info = A.run_security_info(str(a / "ca.pem"), str(tmp_path / "r.json"))
    assert info["revoked_cns"] == ["operator-bob.demo", "operator-zed.demo"]
    assert info["generation"] == 3


def _cert(ca_dir, cn, not_before, not_after):
    ca_key, ca_cert = K.load_key(ca_dir / "ca.key"), K.load_cert(ca_dir / "ca.pem")
    key = ca_key                              # any key: only the dates are looked at
    return (x509.CertificateBuilder().subject_name(K._name(cn)).issuer_name(ca_cert.subject)
            .public_key(key.public_key()).serial_number(3)
            .not_valid_before(not_before).not_valid_after(not_after)
            .sign(ca_key, hashes.SHA256()))


def test_a_certificate_is_valid_from_its_start_to_its_end_inclusive(swarms):
    a, _ = swarms
    start = dt.datetime(2030, 1, 2, 3, 4, tzinfo=dt.timezone.utc)
    end = dt.datetime(2031, 5, 6, 7, 8, tzinfo=dt.timezone.utc)
    c = _cert(a, "x", start, end)
    assert A._validity(c, "W", start) is None
    assert A._validity(c, "W", end) is None
    assert A._validity(c, "W", start - dt.timedelta(seconds=1)) == (
        "W is not valid before 2030-01-02 03:04 UTC (check this host's clock)")
    assert A._validity(c, "W", end + dt.timedelta(seconds=1)) == (
        "W expired on 2031-05-06 (re-issue it: `swarmctl keys add` or `keys rotate`)")


def test_current_files_of_the_swarm_are_not_refused(swarms):
    a, _ = swarms
    spec = spec_of(a, "operator-alice")
    assert A.local_refusal(spec) is None
    assert A.local_refusal(spec, {}) is None
    assert A.local_refusal(spec, A.run_security_info(spec.ca, str(a / K.ROSTER))) is None
    assert A.local_refusal(spec, {"ca_sha256": "", "revoked_cns": None}) is None


def test_an_identity_or_ca_out_of_its_validity_is_refused_locally(swarms):
    a, _ = swarms
    spec = spec_of(a, "operator-alice")
    cert, ca = K.load_cert(spec.cert), K.load_cert(spec.ca)
    late = cert.not_valid_after_utc + dt.timedelta(minutes=1)
    assert A.local_refusal(spec, now=late) == (
        f"the certificate of operator-alice ({spec.cert}) expired on "
        f"{cert.not_valid_after_utc:%Y-%m-%d} (re-issue it: `swarmctl keys add` or `keys rotate`)")
    early = ca.not_valid_before_utc - dt.timedelta(minutes=1)
    assert A.local_refusal(spec, now=early).startswith(
        f"the certificate of operator-alice ({spec.cert}) is not valid before")
    # the CA expires after its identities: between the two, the CA is named
    ca_late = ca.not_valid_after_utc + dt.timedelta(minutes=1)
    assert A.local_refusal(spec, now=ca_late).startswith("the certificate of operator-alice")
    # a CA that expired while the identity's certificate is still valid
    spec2 = SB.SecuritySpec(spec.cert, spec.ca, spec.key, "operator-alice", "demo")
    between = cert.not_valid_after_utc - dt.timedelta(days=1)
    assert A.local_refusal(spec2, now=ca.not_valid_after_utc + dt.timedelta(days=1)) == (
        f"the certificate of operator-alice ({spec.ca}) expired on "
        f"{ca.not_valid_after_utc:%Y-%m-%d} (re-issue it: `swarmctl keys add` or `keys rotate`)")
    assert A.local_refusal(spec2, now=between) is None


def test_the_ca_is_checked_when_the_identity_is_valid(swarms, tmp_path):
    a, _ = swarms
    start = dt.datetime(2020, 1, 1, tzinfo=dt.timezone.utc)
    old = _cert(a, "swarmctl-ca-g1.demo", start, start + dt.timedelta(days=1))
    (tmp_path / "old-ca.pem").write_bytes(K._pem_cert(old))
    spec = SB.SecuritySpec(str(tmp_path / "old-ca.pem"), str(a / "operator-alice.pem"),
                           str(a / "operator-alice.key"), "operator-alice", "demo")
    assert A.local_refusal(spec) == (
        f"the CA certificate {tmp_path / 'old-ca.pem'} expired on 2020-01-02 (re-issue it: "
        f"`swarmctl keys add` or `keys rotate`)")


def test_a_ca_other_than_the_runs_is_named_with_the_runs(swarms):
    a, b = swarms
    spec = spec_of(b, "operator-alice")
    announced = A.run_security_info(str(a / "ca.pem"), str(a / K.ROSTER))
    assert A.local_refusal(spec, announced) == (
        f"{spec.ca} (swarmctl-ca-g1.demo) is not the swarm's CA (the run's is "
        f"swarmctl-ca-g1.demo): the certificate of operator-alice is of another CA or CA "
        f"generation; get ca.pem, swarm.json and a new pair from the swarm's issuing machine")
    anon = {"ca_sha256": announced["ca_sha256"]}
    assert f"(the run's is {announced['ca_sha256'][:16]})" in A.local_refusal(spec, anon)


def test_a_revoked_identity_is_told_how_to_get_a_new_pair(swarms):
    a, _ = swarms
    spec = spec_of(a, "operator-bob")
    announced = {**A.run_security_info(str(a / "ca.pem"), str(a / K.ROSTER)),
                 "revoked_cns": ["operator-bob.demo"]}
    assert A.local_refusal(spec, announced) == (
        "operator-bob (operator-bob.demo) is revoked in the swarm's roster: its access control "
        "admits it no more; `swarmctl keys add DIR operator bob` on the issuing machine "
        "issues a new pair")
    assert A.local_refusal(spec_of(a, "operator-alice"), announced) is None
    assert A.local_refusal(spec, {"revoked_cns": ["operator-bob.demo"]}).startswith(
        "operator-bob (operator-bob.demo) is revoked")


@pytest.mark.parametrize("ep, hp", [
    ("tls/127.0.0.1:7447", ("127.0.0.1", 7447)),
    ("tls/[::1]:7448?iface=lo", ("::1", 7448)),
    ("tls/gcs.local:1#x", ("gcs.local", 1)),
    ("tls/h:2?a=b#c", ("h", 2)),
    ("tls/Xgcs:3", ("Xgcs", 3)),                          # only brackets are stripped
    ("tls/h:4?root_ca_certificate=/etc/ca.pem", ("h", 4)),  # the first / ends the protocol
])
def test_an_endpoint_is_host_and_port(ep, hp):
    assert A._host_port(ep) == hp


def test_the_tls_alert_of_an_error_in_words():
    def err(reason):
        return type("E", (ssl.SSLError,), {"reason": reason})("msg")
    assert A._alert(err("TLSV13_ALERT_CERTIFICATE_REQUIRED")) == "TLS alert: certificate required"
    assert A._alert(err("TLSV1_ALERT_UNKNOWN_CA")) == "TLS alert: unknown ca"
    assert A._alert(err("SSLV3_ALERT_BAD_CERTIFICATE")) == "TLS alert: bad certificate"
    assert A._alert(err("WRONG_VERSION_NUMBER")) == "wrong version number"
    e = err(None)
    assert A._alert(e) == str(e) != ""          # no reason: the error's own words
    assert A._alert(err("")) == str(e)


def test_a_key_id_is_eight_hex_digits_or_a_question_mark(swarms):
    a, _ = swarms
    ca, cert = K.load_cert(a / "ca.pem"), K.load_cert(a / "operator-alice.pem")
    ski = ca.extensions.get_extension_for_class(x509.SubjectKeyIdentifier).value.digest
    assert A._key_id(ca) == ski.hex()[:8]
    assert A._key_id(cert, authority=True) == ski.hex()[:8]
    assert A._key_id(cert) == "?"                   # identities carry no subject key id
    assert A._key_id(ca, authority=True) == "?"


# ------------------------------------------------------------------ the handshake
class Listener:
    """A TLS listener on a free loopback port that serves each connection one way:
    "hold" (admit and wait for the client), "close" (admit, then close)."""

    def __init__(self, cert_dir, ident, client_ca=None, mode="hold", max_conns=1,
                 host="127.0.0.1"):
        self.ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
        self.ctx.load_cert_chain(str(cert_dir / f"{ident}.pem"), str(cert_dir / f"{ident}.key"))
        if client_ca is not None:
            self.ctx.verify_mode = ssl.CERT_REQUIRED
            self.ctx.load_verify_locations(str(client_ca))
        self.mode, self.max_conns = mode, max_conns
        self.sock = socket.create_server((host, 0))
        self.sock.settimeout(5.0)
        self.endpoint = f"tls/{host}:{self.sock.getsockname()[1]}"
        self.thread = threading.Thread(target=self._serve, daemon=True)

    def _serve(self):
        for _ in range(self.max_conns):
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            conn.settimeout(5.0)
            try:
                with self.ctx.wrap_socket(conn, server_side=True) as tls:
                    if self.mode == "hold":
                        try:
                            tls.recv(1)          # until the client leaves
                        except (OSError, ssl.SSLError):
                            pass
            except (OSError, ssl.SSLError):
                conn.close()

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.sock.close()
        self.thread.join(10.0)


def test_nothing_listening_cannot_be_told(swarms):
    s = socket.create_server(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    assert A.probe(f"tls/127.0.0.1:{port}", spec_of(swarms[0], "operator-alice"),
                   timeout_s=1.0) is None


def test_a_listener_of_the_swarm_that_admits_us_is_no_refusal(swarms):
    a, _ = swarms
    with Listener(a, "vehicle-1", client_ca=a / "ca.pem") as lst:
        assert A.probe(lst.endpoint, spec_of(a, "operator-alice"), timeout_s=0.3) is None


def test_a_listener_of_another_ca_is_named_with_its_issuer_and_ca_key(swarms):
    a, b = swarms          # on 127.0.0.2: the second look goes to the same host, not localhost
    with Listener(b, "vehicle-1", client_ca=b / "ca.pem", max_conns=2, host="127.0.0.2") as lst:
        why = A.probe(lst.endpoint, spec_of(a, "operator-alice"), timeout_s=2.0)
    kid_b = A._key_id(K.load_cert(b / "ca.pem"))
    kid_a = A._key_id(K.load_cert(a / "ca.pem"))
    assert kid_a != kid_b
    assert why == (f"the listener at {lst.endpoint} shows a certificate (vehicle-1.demo, issued "
                   f"by CN=swarmctl-ca-g1.demo, CA key {kid_b}) not issued by your CA "
                   f"{a / 'ca.pem'} (swarmctl-ca-g1.demo, key {kid_a}): your keys are of another "
                   f"swarm CA or CA generation; get ca.pem, swarm.json and a new pair from the "
                   f"swarm's issuing machine")


def test_a_listener_of_another_ca_that_does_not_answer_twice_is_named_without_it(swarms):
    a, b = swarms
    with Listener(b, "vehicle-1", client_ca=b / "ca.pem", max_conns=1) as lst:
        out = []                 # the second look (never accepted) is bounded by timeout_s
        prober = threading.Thread(target=lambda: out.append(
            A.probe(lst.endpoint, spec_of(a, "operator-alice"), timeout_s=1.0)), daemon=True)
        prober.start()
        prober.join(10.0)
        assert not prober.is_alive(), "the second look was not bounded by timeout_s"
    why = out[0]
    assert why.startswith(f"the listener at {lst.endpoint} shows a certificate not issued by "
                          f"your CA {a / 'ca.pem'} (swarmctl-ca-g1.demo, key ")


def test_a_listener_that_refuses_our_certificate_says_so_by_alert(swarms):
    """Our CA signed the listener's certificate, but it takes clients of another CA: TLS
    1.3 sends its verdict (unknown ca) after the handshake, on our first read."""
    a, b = swarms
    with Listener(a, "vehicle-1", client_ca=b / "ca.pem") as lst:
        why = A.probe(lst.endpoint, spec_of(a, "operator-alice"), timeout_s=2.0)
    assert why == (f"the listener at {lst.endpoint} refused the certificate of operator-alice "
                   f"(TLS alert: unknown ca): not issued by the swarm's CA")


def test_a_listener_that_closes_after_the_handshake_did_not_admit_us(swarms):
    a, _ = swarms
    with Listener(a, "vehicle-1", client_ca=a / "ca.pem", mode="close") as lst:
        why = A.probe(lst.endpoint, spec_of(a, "operator-alice"), timeout_s=2.0)
    assert why == (f"the listener at {lst.endpoint} closed the link after the TLS handshake "
                   f"(it did not admit the certificate of operator-alice)")


def test_a_listener_that_is_no_tls_refuses_the_handshake(swarms):
    a, _ = swarms
    srv = socket.create_server(("127.0.0.1", 0))
    srv.settimeout(5.0)
    ep = f"tls/127.0.0.1:{srv.getsockname()[1]}"

    def serve():
        try:
            conn, _ = srv.accept()
        except OSError:
            return
        with conn:
            conn.settimeout(5.0)
            conn.recv(4096)
            conn.sendall(b"HTTP/1.0 400 Bad Request\r\n\r\n")
    t = threading.Thread(target=serve, daemon=True)
    t.start()
    try:
        why = A.probe(ep, spec_of(a, "operator-alice"), timeout_s=2.0)
    finally:
        srv.close()
        t.join(10.0)
    assert why.startswith(f"the listener at {ep} refused the TLS handshake (")
    assert "_" not in why.split("(", 1)[1]            # the reason in words


def test_a_revoked_hyphenated_name_is_told_as_role_and_name(tmp_path):
    K.init_dir(tmp_path / "k", "demo", [1], ["al-ice"])
    d = tmp_path / "k"
    spec = spec_of(d, "operator-al-ice")
    why = A.local_refusal(spec, {"revoked_cns": ["operator-al-ice.demo"]})
    assert "`swarmctl keys add DIR operator al-ice` on the issuing machine" in why


def test_a_key_identifier_without_its_bytes_is_a_question_mark(swarms):
    a, _ = swarms
    ca_key, ca_cert = K.load_key(a / "ca.key"), K.load_cert(a / "ca.pem")
    now = K.now_utc()
    cert = (x509.CertificateBuilder().subject_name(K._name("x")).issuer_name(ca_cert.subject)
            .public_key(ca_key.public_key()).serial_number(9)
            .not_valid_before(now).not_valid_after(now + dt.timedelta(days=1))
            .add_extension(x509.AuthorityKeyIdentifier(None, [x509.DirectoryName(ca_cert.subject)],
                                                       ca_cert.serial_number), critical=False)
            .sign(ca_key, hashes.SHA256()))
    assert A._key_id(cert, authority=True) == "?"


def test_a_listener_silent_in_the_handshake_is_given_up_after_the_timeout(swarms):
    """A listener that accepts and never answers: the handshake is bounded by
    ``timeout_s`` (the probe returns; the bound of this test is 10 times that)."""
    a, _ = swarms
    srv = socket.create_server(("127.0.0.1", 0))
    srv.settimeout(5.0)
    ep = f"tls/127.0.0.1:{srv.getsockname()[1]}"
    held = []

    def serve():
        try:
            conn, _ = srv.accept()
        except OSError:
            return
        held.append(conn)                     # kept open, silent
    t = threading.Thread(target=serve, daemon=True)
    t.start()
    out = []
    prober = threading.Thread(target=lambda: out.append(
        A.probe(ep, spec_of(a, "operator-alice"), timeout_s=0.5)), daemon=True)
    prober.start()
    prober.join(5.0)
    finished = not prober.is_alive()
    for c in held:
        c.close()
    srv.close()
    t.join(10.0)
    prober.join(10.0)
    assert finished, "the handshake was not bounded by timeout_s"
    assert out[0].startswith(f"the listener at {ep} closed the TLS handshake (")
