"""Signed operator commands (pure: bytes in, an identity and bytes out): the envelope,
what the signature covers, and each reason a verifier refuses one."""
from __future__ import annotations

import base64
import datetime as dt
import json
import time

import pytest
from cryptography import x509
from cryptography.hazmat.primitives import hashes
from cryptography.hazmat.primitives.asymmetric import ec

from swarmctl.security import keys as K
from swarmctl.security import signing as S
from swarmctl.security.signing import CommandSigner, CommandVerifier, SignatureRefused

KEY = "swarmctl/demo/cmd/1/stop"


@pytest.fixture(scope="module")
def kd(tmp_path_factory):
    d = tmp_path_factory.mktemp("sign") / "keys"
    K.init_dir(d, "demo", [1], ["alice"], ["eve"])
    return d


def signer(kd, ident):
    return CommandSigner.from_files(kd / f"{ident}.pem", kd / f"{ident}.key")


def verifier(kd, **kw):
    return CommandVerifier(K.load_cert(kd / "ca.pem"), K.load_roster(kd / K.ROSTER), **kw)


def refused(v, data, now=1000.0, key=KEY) -> str:
    with pytest.raises(SignatureRefused) as e:
        v.verify(key, data, now=now)
    return str(e.value)


def test_the_envelope_carries_cert_time_key_body_and_a_p256_signature_over_them(kd):
    """schema, the signer's PEM, t, the key, base64 body; the ECDSA-P256-SHA256 signature
    is over b"swarmctl.signed/1\\n<key>\\n<repr(float t)>\\n<body>"."""
    s = signer(kd, "operator-alice")
    assert s.identity == "operator-alice"
    assert s.cert_pem == (kd / "operator-alice.pem").read_bytes()
    env = json.loads(s.sign(KEY, b'{"a": 1}', now=1000))
    assert set(env) == {"schema", "cert", "t", "key", "body", "sig"}
    assert env["schema"] == "swarmctl.signed/1" == S.SCHEMA
    assert env["cert"] == (kd / "operator-alice.pem").read_text()
    assert env["t"] == 1000.0 and isinstance(env["t"], float)
    assert env["key"] == KEY
    assert base64.b64decode(env["body"]) == b'{"a": 1}'
    signed = b"swarmctl.signed/1\n" + KEY.encode() + b"\n1000.0\n" + b'{"a": 1}'
    assert S._signed_bytes(KEY, 1000, b'{"a": 1}') == signed
    cert = K.load_cert(kd / "operator-alice.pem")
    cert.public_key().verify(base64.b64decode(env["sig"]), signed, ec.ECDSA(hashes.SHA256()))


def test_signing_without_a_time_uses_the_clock_and_verifies_now(kd):
    before = time.time()
    data = signer(kd, "operator-alice").sign(KEY, b"{}")
    t = json.loads(data)["t"]
    assert before <= t <= time.time()
    who, body = verifier(kd).verify(KEY, data)
    assert (who.ident, body) == ("operator-alice", b"{}")


def test_a_certificate_not_of_the_scheme_signs_as_unknown(kd, tmp_path):
    """The signer names itself from its certificate; a CN that is no identity is "?"."""
    ca_key, ca_cert = K.load_key(kd / "ca.key"), K.load_cert(kd / "ca.pem")
    key, cert = K.issue(ca_key, ca_cert, K.Identity("operator", "x", "demo"))
    odd = (x509.CertificateBuilder().subject_name(K._name("somebody"))
           .issuer_name(ca_cert.subject).public_key(key.public_key()).serial_number(5)
           .not_valid_before(cert.not_valid_before_utc).not_valid_after(cert.not_valid_after_utc)
           .sign(ca_key, hashes.SHA256()))
    (tmp_path / "o.pem").write_bytes(K._pem_cert(odd))
    (tmp_path / "o.key").write_bytes(K._pem_key(key))
    assert CommandSigner.from_files(tmp_path / "o.pem", tmp_path / "o.key").identity == "?"
    (tmp_path / "n.pem").write_bytes(K._pem_cert(
        x509.CertificateBuilder().subject_name(x509.Name([])).issuer_name(ca_cert.subject)
        .public_key(key.public_key()).serial_number(6)
        .not_valid_before(cert.not_valid_before_utc).not_valid_after(cert.not_valid_after_utc)
        .sign(ca_key, hashes.SHA256())))
    assert CommandSigner.from_files(tmp_path / "n.pem", tmp_path / "o.key").identity == "?"


def test_the_verifier_returns_the_sender_and_the_body(kd):
    v = CommandVerifier.from_files(kd / "ca.pem", kd / K.ROSTER)
    assert (v.roles, v.max_age_s) == (("operator",), 300.0)
    data = signer(kd, "operator-alice").sign(KEY, b"body", now=1000.0)
    assert v.verify(KEY, data, now=1000.0) == (K.Identity("operator", "alice", "demo"), b"body")


@pytest.mark.parametrize("data", [b"not json", b"[1, 2]", b'"x"', b"{}",
                                  b'{"schema": "swarmctl.signed/2"}', b"\xff\xfe"])
def test_anything_but_a_signed_envelope_is_an_unsigned_command(kd, data):
    assert refused(verifier(kd), data) == ("unsigned command (this swarm takes commands signed "
                                           "by an operator's key)")


@pytest.mark.parametrize("change", [
    {"cert": None, "drop": "cert"}, {"drop": "t"}, {"drop": "key"}, {"drop": "body"},
    {"drop": "sig"}, {"t": "soon"}, {"t": None}, {"body": "e30=!"}, {"sig": "####"},
    {"body": "e30"},
])
def test_an_envelope_missing_or_mangling_a_field_is_malformed(kd, change):
    env = json.loads(signer(kd, "operator-alice").sign(KEY, b"{}", now=1000.0))
    change = dict(change)
    if "drop" in change:
        del env[change.pop("drop")]
    env.update({k: v for k, v in change.items() if k != "cert"})
    assert refused(verifier(kd), json.dumps(env).encode()) == "malformed signed envelope"


def test_the_signature_binds_the_key(kd):
    data = signer(kd, "operator-alice").sign(KEY, b"{}", now=1000.0)
    assert refused(verifier(kd), data, key="swarmctl/demo/cmd/2/stop") == (
        "signed for 'swarmctl/demo/cmd/1/stop', received on 'swarmctl/demo/cmd/2/stop'")
    env = json.loads(data)
    env["key"] = "swarmctl/demo/cmd/2/stop"          # the envelope's key edited to match
    assert refused(verifier(kd), json.dumps(env).encode(), key="swarmctl/demo/cmd/2/stop") == (
        "bad signature (claimed sender operator-alice)")


def test_the_signature_binds_the_time_and_the_body(kd):
    env = json.loads(signer(kd, "operator-alice").sign(KEY, b"{}", now=1000.0))
    for field, value in (("t", 1000.5), ("body", base64.b64encode(b"{ }").decode())):
        bad = {**env, field: value}
        assert refused(verifier(kd), json.dumps(bad).encode()) == (
            "bad signature (claimed sender operator-alice)")
    bad = {**env, "sig": base64.b64encode(b"\x00" * 8).decode()}     # not even DER
    assert refused(verifier(kd), json.dumps(bad).encode()) == (
        "bad signature (claimed sender operator-alice)")


def test_a_command_is_accepted_up_to_max_age_either_side_and_refused_past_it(kd):
    """|now - t| <= max_age_s: older is a replay, later than now by as much is a clock
    apart; both edges included."""
    v = verifier(kd)
    data = signer(kd, "operator-alice").sign(KEY, b"{}", now=1000.0)
    for now in (700.0, 1000.0, 1300.0):
        assert v.verify(KEY, data, now=now)[1] == b"{}"
    assert refused(v, data, now=1300.5) == ("signed 300 s from now (more than 300 s: replayed, "
                                            "or clocks apart)")
    assert refused(v, data, now=699.5) == ("signed -300 s from now (more than 300 s: replayed, "
                                           "or clocks apart)")
    short = verifier(kd, max_age_s=10.0)
    assert short.verify(KEY, data, now=1010.0)[1] == b"{}"
    assert refused(short, data, now=1011.0) == ("signed 11 s from now (more than 10 s: "
                                                "replayed, or clocks apart)")


@pytest.mark.parametrize("t", ["NaN", "Infinity", "-Infinity"])
def test_a_time_that_is_no_number_is_refused(kd, t):
    env = json.loads(signer(kd, "operator-alice").sign(KEY, b"{}", now=1000.0))
    text = json.dumps(env).replace('"t": 1000.0', f'"t": {t}')
    with pytest.raises(SignatureRefused, match="s from now"):
        verifier(kd).verify(KEY, text.encode(), now=1000.0)


def test_only_the_roles_allowed_may_send(kd):
    data = signer(kd, "observer-eve").sign(KEY, b"{}", now=1000.0)
    assert refused(verifier(kd), data) == "observer-eve may not send commands (only operators)"
    assert refused(verifier(kd, roles=("operator", "vehicle")), data) == (
        "observer-eve may not send commands (only operators, vehicles)")
    who, _ = verifier(kd, roles=("observer",)).verify(KEY, data, now=1000.0)
    assert who.ident == "observer-eve"


def _forged(kd, tmp_path, *, ca=None, not_before=None, not_after=None, cn="operator-mallory.demo"):
    """An envelope signed by a certificate of ``ca`` (default: the swarm's) with the
    validity given; signed correctly."""
    ca_key, ca_cert = ca or (K.load_key(kd / "ca.key"), K.load_cert(kd / "ca.pem"))
    key = ec.generate_private_key(ec.SECP256R1())
    now = K.now_utc()
    cert = (x509.CertificateBuilder().subject_name(K._name(cn)).issuer_name(ca_cert.subject)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(not_before or now - dt.timedelta(days=1))
            .not_valid_after(not_after or now + dt.timedelta(days=1))
            .sign(ca_key, hashes.SHA256()))
    return CommandSigner(K._pem_cert(cert), key, "x").sign(KEY, b"{}", now=1000.0), cert


def test_the_signer_certificate_must_be_of_the_swarm_ca_valid_now_and_current(kd, tmp_path):
    v = verifier(kd)
    other = K.make_ca("demo", 1)
    data, _ = _forged(kd, tmp_path, ca=other)
    assert refused(v, data) == "signer certificate not issued by this swarm's CA"
    now = K.now_utc()
    data, _ = _forged(kd, tmp_path, not_after=now - dt.timedelta(minutes=1),
                      cn="operator-alice.demo")
    assert refused(v, data) == "signer certificate operator-alice.demo expired or not yet valid"
    data, _ = _forged(kd, tmp_path, not_before=now + dt.timedelta(minutes=1),
                      cn="operator-alice.demo")
    assert refused(v, data) == "signer certificate operator-alice.demo expired or not yet valid"
    data, _ = _forged(kd, tmp_path, cn="operator-alice.demo")     # the CA's, not the roster's
    assert refused(v, data) == ("signer operator-alice.demo is not a current identity of the "
                                "swarm (revoked or replaced)")
    env = json.loads(data)
    env["cert"] = "-----BEGIN CERTIFICATE-----\nAAAA\n-----END CERTIFICATE-----\n"
    assert refused(v, json.dumps(env).encode()) == "signer certificate is not PEM"


def test_a_verified_certificate_is_remembered_by_digest(kd):
    """The checks of a certificate run once: after a first verify the same PEM is
    admitted from the cache (and a refused one is not cached)."""
    v = verifier(kd)
    s = signer(kd, "operator-alice")
    v.verify(KEY, s.sign(KEY, b"{}", now=1000.0), now=1000.0)
    assert list(v._known.values()) == [K.Identity("operator", "alice", "demo")]
    v.roster.identities.clear()                      # would refuse it now
    assert v.verify(KEY, s.sign(KEY, b"2", now=1000.0), now=1000.0)[1] == b"2"
    refused(v, signer(kd, "observer-eve").sign(KEY, b"{}", now=1000.0))
    assert len(v._known) == 1


def test_a_signer_certificate_is_valid_from_its_first_to_its_last_second(kd, tmp_path,
                                                                          monkeypatch):
    """Validity is closed: at exactly not_valid_before and at exactly not_valid_after
    the certificate is current (the verifier's clock pinned to those instants)."""
    start = dt.datetime(2030, 1, 1, 12, 0, 0, tzinfo=dt.timezone.utc)
    end = dt.datetime(2030, 1, 2, 12, 0, 0, tzinfo=dt.timezone.utc)
    data, _ = _forged(kd, tmp_path, not_before=start, not_after=end, cn="operator-alice.demo")
    for now, ok in ((start, True), (end, True), (start - dt.timedelta(seconds=1), False),
                    (end + dt.timedelta(seconds=1), False)):
        monkeypatch.setattr(K, "now_utc", lambda now=now: now)
        why = refused(verifier(kd), data)
        if ok:   # current: refused further on, by the roster (not this certificate's serial)
            assert why == ("signer operator-alice.demo is not a current identity of the swarm "
                           "(revoked or replaced)")
        else:
            assert why == "signer certificate operator-alice.demo expired or not yet valid"
