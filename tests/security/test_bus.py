"""The Zenoh side of a secured swarm, as data (pure: no session is opened): the TLS
block, the access-control document built from a roster, the checked ``SecuritySpec``
from the key files and which identity a command uses from a key directory."""
from __future__ import annotations

import shutil

import pytest

from swarmctl.security import bus as SB
from swarmctl.security import keys as K


@pytest.fixture()
def kd(tmp_path):
    d = tmp_path / "keys"
    K.init_dir(d, "demo", [1, 2], ["alice"], ["eve"], routers=["gcs"])
    return d


def test_the_tls_block_is_mutual_with_one_certificate_both_ways():
    spec = SB.SecuritySpec("ca.pem", "v.pem", "v.key", "vehicle-1", "demo")
    assert spec.tls_config() == {
        "root_ca_certificate": "ca.pem", "listen_certificate": "v.pem",
        "listen_private_key": "v.key", "connect_certificate": "v.pem",
        "connect_private_key": "v.key", "enable_mtls": True, "verify_name_on_connect": False}
    assert spec.access_control() is None
    assert SB.SecuritySpec("a", "b", "c", "d", "e", '{"enabled": true}').access_control() == {
        "enabled": True}


def test_the_access_control_lets_each_role_do_its_part_and_denies_the_rest():
    """Default deny. Everybody subscribes to and reads the swarm's keys; a vehicle puts
    only its own state keys (flat and spatial) and answers only its own commands;
    operators query commands, answer, publish obstacles and health; observers publish
    health only; routers forward everything of the swarm."""
    r = K.Roster("demo", identities={
        "vehicle-2": {"role": "vehicle", "cn": "vehicle-2.r3.demo", "serial": "2"},
        "vehicle-10": {"role": "vehicle", "cn": "vehicle-10.demo", "serial": "a"},
        "operator-bob": {"role": "operator", "cn": "operator-bob.demo", "serial": "b"},
        "operator-al": {"role": "operator", "cn": "operator-al.demo", "serial": "c"},
        "observer-eve": {"role": "observer", "cn": "observer-eve.demo", "serial": "e"},
    })
    p = "swarmctl/demo"
    both = ["ingress", "egress"]
    assert SB.build_acl(r) == {
        "enabled": True, "default_permission": "deny",
        "rules": [
            {"id": "subscribe", "permission": "allow", "flows": both,
             "messages": ["declare_subscriber"], "key_exprs": [f"{p}/**"]},
            {"id": "read", "permission": "allow", "flows": ["egress"],
             "messages": ["put", "delete"], "key_exprs": [f"{p}/**"]},
            {"id": "command-vehicles", "permission": "allow", "flows": ["egress"],
             "messages": ["query"], "key_exprs": [f"{p}/cmd/**"]},
            {"id": "operator", "permission": "allow", "flows": ["ingress"],
             "messages": ["query"], "key_exprs": [f"{p}/cmd/**"]},
            {"id": "operator-answers", "permission": "allow", "flows": ["egress"],
             "messages": ["reply", "declare_queryable"], "key_exprs": [f"{p}/cmd/**"]},
            {"id": "operator-publishes", "permission": "allow", "flows": ["ingress"],
             "messages": ["put"], "key_exprs": [f"{p}/obstacles/**", f"{p}/health"]},
            {"id": "observer-publishes", "permission": "allow", "flows": ["ingress"],
             "messages": ["put"], "key_exprs": [f"{p}/health"]},
            {"id": "vehicle-2", "permission": "allow", "flows": ["ingress"],
             "messages": ["put", "delete"],
             "key_exprs": [f"{p}/vehicles/2/**", f"{p}/cells/*/vehicles/2/**"]},
            {"id": "vehicle-2-answers", "permission": "allow", "flows": ["ingress"],
             "messages": ["declare_queryable", "reply"], "key_exprs": [f"{p}/cmd/2/**"]},
            {"id": "vehicle-10", "permission": "allow", "flows": ["ingress"],
             "messages": ["put", "delete"],
             "key_exprs": [f"{p}/vehicles/10/**", f"{p}/cells/*/vehicles/10/**"]},
            {"id": "vehicle-10-answers", "permission": "allow", "flows": ["ingress"],
             "messages": ["declare_queryable", "reply"], "key_exprs": [f"{p}/cmd/10/**"]},
            {"id": "router", "permission": "allow", "flows": both,
             "messages": ["put", "delete", "declare_subscriber", "query", "declare_queryable",
                          "reply"], "key_exprs": [f"{p}/**"]},
        ],
        "subjects": [
            {"id": "vehicle-2", "cert_common_names": ["vehicle-2.r3.demo"]},
            {"id": "vehicle-10", "cert_common_names": ["vehicle-10.demo"]},
            {"id": "operator", "cert_common_names": ["operator-al.demo", "operator-bob.demo"]},
            {"id": "observer", "cert_common_names": ["observer-eve.demo"]},
        ],
        "policies": [
            {"subjects": ["vehicle-2"], "rules": ["subscribe", "read", "command-vehicles",
                                                  "vehicle-2", "vehicle-2-answers"]},
            {"subjects": ["vehicle-10"], "rules": ["subscribe", "read", "command-vehicles",
                                                   "vehicle-10", "vehicle-10-answers"]},
            {"subjects": ["operator"], "rules": ["subscribe", "read", "operator",
                                                 "operator-answers", "operator-publishes"]},
            {"subjects": ["observer"], "rules": ["subscribe", "read", "observer-publishes"]},
        ]}


def test_a_router_of_the_roster_is_a_subject_with_the_router_rule():
    r = K.Roster("s", identities={
        "router-gcs": {"role": "router", "cn": "router-gcs.s", "serial": "1"}})
    acl = SB.build_acl(r)
    assert acl["subjects"] == [{"id": "router", "cert_common_names": ["router-gcs.s"]}]
    assert acl["policies"] == [{"subjects": ["router"], "rules": ["subscribe", "read", "router"]}]


def test_a_spec_from_files_resolves_paths_and_carries_the_identity_and_acl(kd, monkeypatch):
    monkeypatch.chdir(kd.parent)
    spec = SB.from_files("keys/ca.pem", "keys/vehicle-1.pem", "keys/vehicle-1.key")
    assert spec.ca == str((kd / "ca.pem").resolve())
    assert spec.cert == str((kd / "vehicle-1.pem").resolve())
    assert spec.key == str((kd / "vehicle-1.key").resolve())
    assert (spec.identity, spec.swarm) == ("vehicle-1", "demo")
    assert spec.access_control() == SB.build_acl(K.load_roster(kd / K.ROSTER))
    assert SB.from_files(kd / "ca.pem", kd / "vehicle-1.pem", kd / "vehicle-1.key",
                         acl=False).access_control_json == ""
    other = kd.parent / "elsewhere.json"
    shutil.copy(kd / K.ROSTER, other)
    assert SB.from_files(kd / "ca.pem", kd / "vehicle-1.pem", kd / "vehicle-1.key",
                         other).swarm == "demo"
    spec = SB.from_dir(kd, "operator-alice", acl=False)
    assert (spec.identity, spec.access_control_json) == ("operator-alice", "")
    assert SB.from_dir(kd, "operator-alice").access_control()["enabled"] is True


def _err(fn, *a, **kw) -> str:
    with pytest.raises(K.KeyError_) as e:
        fn(*a, **kw)
    return str(e.value)


def test_each_missing_or_wrong_file_is_named_with_its_field(kd, tmp_path):
    ca, cert, key = kd / "ca.pem", kd / "vehicle-1.pem", kd / "vehicle-1.key"
    nope = tmp_path / "nope"
    assert _err(SB.from_files, nope, cert, key) == f"bus.security.ca: no such file {nope}"
    assert _err(SB.from_files, ca, nope, key, what="W") == f"W.cert: no such file {nope}"
    assert _err(SB.from_files, ca, cert, nope) == f"bus.security.key: no such file {nope}"
    assert _err(SB.from_files, ca, cert, key, nope) == f"bus.security.roster: no such file {nope}"
    assert _err(SB.from_files, ca, cert, kd) == f"bus.security.key: no such file {kd}"
    junk = tmp_path / "junk.pem"
    junk.write_text("x")
    assert _err(SB.from_files, ca, junk, key) == f"bus.security: {junk}: not a PEM certificate"
    assert _err(SB.from_files, ca, cert, key, junk, what="W") == (
        f"W: {junk}: not JSON: Expecting value: line 1 column 1 (char 0)")
    assert _err(SB.from_files, ca, cert, kd / "vehicle-2.key") == (
        f"bus.security.key: {kd / 'vehicle-2.key'} is not the private key of {cert}")
    other = tmp_path / "other"
    K.init_dir(other, "demo", [1], ["alice"])
    assert _err(SB.from_files, other / "ca.pem", cert, key) == (
        f"bus.security.cert: {cert} is not issued by the CA {other / 'ca.pem'}")


def test_a_certificate_the_roster_does_not_admit_says_why(kd, tmp_path):
    ca, roster = kd / "ca.pem", kd / K.ROSTER
    shutil.copy(kd / "vehicle-1.pem", tmp_path / "v1.pem")
    shutil.copy(kd / "vehicle-1.key", tmp_path / "v1.key")
    shutil.copy(kd / "vehicle-2.pem", tmp_path / "v2.pem")
    shutil.copy(kd / "vehicle-2.key", tmp_path / "v2.key")
    r = K.load_roster(roster)
    serial2 = r.identities["vehicle-2"]["serial"]
    K.add(kd, "vehicle", "1")                 # vehicle-1 replaced (and its old serial revoked)
    K.revoke(kd, "vehicle-2")

    def why(pem, key):
        return _err(SB.from_files, ca, pem, key, roster)
    head = f"bus.security.cert: {tmp_path / 'v2.pem'} (vehicle-2.demo) is not a current identity of {roster}: "
    assert why(tmp_path / "v2.pem", tmp_path / "v2.key") == head + (
        f"vehicle-2 was revoked (serial {serial2})")
    # replaced, not (yet) listed as revoked
    r = K.load_roster(roster)
    r.revoked = []
    roster.write_text(r.to_json())
    assert why(tmp_path / "v1.pem", tmp_path / "v1.key").endswith(
        ": replaced by a newer certificate of vehicle-1 (vehicle-1.r2.demo)")
    assert why(tmp_path / "v2.pem", tmp_path / "v2.key").endswith(": vehicle-2 is not in the roster")
    r.swarm = "other"
    roster.write_text(r.to_json())
    assert why(tmp_path / "v2.pem", tmp_path / "v2.key").endswith(
        ": not a certificate of swarm other")
    ca_key, ca_cert = K.load_key(kd / "ca.key"), K.load_cert(ca)
    k, c = K.issue(ca_key, ca_cert, K.Identity("vehicle", "1", "demo"))
    c = (K.x509.CertificateBuilder().subject_name(K._name("nobody"))
         .issuer_name(ca_cert.subject).public_key(k.public_key()).serial_number(7)
         .not_valid_before(c.not_valid_before_utc).not_valid_after(c.not_valid_after_utc)
         .sign(ca_key, K.hashes.SHA256()))
    (tmp_path / "n.pem").write_bytes(K._pem_cert(c))
    (tmp_path / "n.key").write_bytes(K._pem_key(k))
    assert why(tmp_path / "n.pem", tmp_path / "n.key").endswith(
        "(nobody) is not a current identity of " + f"{roster}: not a certificate of swarm other")


def test_from_dir_names_the_directory_and_identity(kd, tmp_path):
    assert _err(SB.from_dir, tmp_path / "nope", "vehicle-1") == (
        f"--keys {tmp_path / 'nope'}: no such directory")
    assert _err(SB.from_dir, kd, "vehicle-9") == (
        f"--keys {kd} (vehicle-9).cert: no such file {kd / 'vehicle-9.pem'}")


def test_the_identity_of_a_command_is_the_one_wanted_or_the_only_one_of_its_roles(kd):
    """Roles in order of preference: the first role with exactly one key decides;
    several keys of that role must be chosen between."""
    assert SB.pick_identity(kd, ("operator",), "vehicle-2") == "vehicle-2"
    assert SB.pick_identity(kd, ("operator",)) == "operator-alice"
    assert SB.pick_identity(kd, ("observer", "operator")) == "observer-eve"
    assert SB.pick_identity(kd, ("pilot", "router")) == "router-gcs"
    assert _err(SB.pick_identity, kd, ("vehicle", "operator")) == (
        f"--keys {kd}: several vehicle keys (vehicle-1, vehicle-2); choose one with --identity")
    assert _err(SB.pick_identity, kd, ("pilot", "admin")) == f"--keys {kd}: no pilot or admin key here"
    assert _err(SB.pick_identity, kd, ("operator",), "operator-zed") == (
        f"--identity operator-zed: no operator-zed.key in {kd}")


def test_a_wanted_identity_that_was_revoked_is_told_so(kd):
    K.add(kd, "operator", "alice")                         # alice.r2, the first revoked
    K.revoke(kd, "operator-alice")                         # and then alice.r2 itself
    serial = K.load_roster(kd / K.ROSTER).revoked[-1]["serial"]
    assert _err(SB.pick_identity, kd, ("operator",), "operator-alice") == (
        f"--identity operator-alice: operator-alice is revoked in {kd / K.ROSTER} "
        f"(serial {serial}; `keys revoke` removed its key): the swarm admits it no more; "
        f"`swarmctl keys add {kd} operator alice` issues a new pair")
    # an identity still in the roster whose key is not here is only missing
    (kd / "vehicle-1.key").unlink()
    assert _err(SB.pick_identity, kd, ("vehicle",), "vehicle-1") == (
        f"--identity vehicle-1: no vehicle-1.key in {kd}")
    # without a readable roster nothing is known of revocations
    (kd / K.ROSTER).unlink()
    assert _err(SB.pick_identity, kd, ("operator",), "operator-alice") == (
        f"--identity operator-alice: no operator-alice.key in {kd}")
    assert SB._revoked_in(kd, "operator-alice") is None


def test_revoked_in_reads_only_the_revocations_of_an_identity_not_in_the_roster(kd):
    K.add(kd, "vehicle", "2")                            # old vehicle-2 revoked, new admitted
    assert SB._revoked_in(kd, "vehicle-2") is None
    assert SB._revoked_in(kd, "vehicle-7") is None
    K.revoke(kd, "observer-eve")
    assert SB._revoked_in(kd, "observer-eve") == (
        f"serial {K.load_roster(kd / K.ROSTER).revoked[-1]['serial']}")


def test_readable_refuses_a_directory_in_place_of_a_file(tmp_path):
    (tmp_path / "f").write_text("")
    assert SB._readable(tmp_path / "f", "x") == tmp_path / "f"
    assert _err(SB._readable, tmp_path, "what") == f"what: no such file {tmp_path}"


def test_an_identity_not_in_the_roster_is_not_called_revoked_for_anothers_revocation(kd, tmp_path):
    """Only a revocation of this certificate's serial makes it "revoked"."""
    shutil.copy(kd / "vehicle-2.pem", tmp_path / "v2.pem")
    shutil.copy(kd / "vehicle-2.key", tmp_path / "v2.key")
    K.add(kd, "vehicle", "1")                        # revokes vehicle-1's first serial
    r = K.load_roster(kd / K.ROSTER)
    del r.identities["vehicle-2"]                    # dropped without a revocation
    (kd / K.ROSTER).write_text(r.to_json())
    assert _err(SB.from_files, kd / "ca.pem", tmp_path / "v2.pem", tmp_path / "v2.key",
                kd / K.ROSTER).endswith(": vehicle-2 is not in the roster")


def test_a_revoked_hyphenated_name_is_told_with_its_role_and_name_apart(tmp_path):
    d = tmp_path / "k"
    K.init_dir(d, "demo", [1], ["al-ice", "bob"])
    K.revoke(d, "operator-al-ice")
    assert _err(SB.pick_identity, d, ("operator",), "operator-al-ice").endswith(
        f"`swarmctl keys add {d} operator al-ice` issues a new pair")


def test_a_file_that_cannot_be_opened_is_named_with_the_reason(tmp_path, monkeypatch):
    (tmp_path / "f").write_text("")

    def refuse(path, *a, **kw):
        raise PermissionError(13, "Permission denied")
    monkeypatch.setattr(SB, "open", refuse, raising=False)   # root reads every file
    assert _err(SB._readable, tmp_path / "f", "what") == (
        f"what: {tmp_path / 'f'} is not readable (Permission denied)")
