"""The key directory of a swarm (pure: files and certificates, no sockets): identities
and their common names, the roster file, the CA and identity certificates, and the
`keys init / add / revoke / rotate` operations, one fact per test."""
from __future__ import annotations

import datetime as dt
import ipaddress
import json
import os
import stat

import pytest
from cryptography import x509
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from swarmctl.security import keys as K


@pytest.fixture(scope="module")
def ca():
    return K.make_ca("demo", 1)


@pytest.fixture()
def kd(tmp_path):
    d = tmp_path / "keys"
    K.init_dir(d, "demo", [1, 2], ["alice"], ["eve"], routers=["gcs"])
    return d


# ------------------------------------------------------------------ identities
@pytest.mark.parametrize("who, ident, cn", [
    (K.Identity("vehicle", "1", "demo"), "vehicle-1", "vehicle-1.demo"),
    (K.Identity("operator", "alice", "s_1", 2), "operator-alice", "operator-alice.r2.s_1"),
    (K.Identity("router", "gcs", "demo", 11), "router-gcs", "router-gcs.r11.demo"),
])
def test_an_identity_is_role_dash_name_and_its_common_name_adds_reissue_and_swarm(who, ident, cn):
    """<role>-<name>; the common name is <ident>.<swarm>, with .r<N> only from the
    second issue on (the first certificate of an identity has no suffix)."""
    assert who.ident == ident
    assert who.common_name == cn
    assert K.parse_common_name(cn) == who


@pytest.mark.parametrize("cn", [
    "vehicle-x.demo",                 # a vehicle's name is its decimal id
    "pilot-1.demo",                   # not a role
    "vehicle-1",                      # no swarm
    "operator-" + "a" * 33 + ".demo",  # names are at most 32 characters
    "operator-a.r.demo",              # .r without a number
    "operator-a.demo.extra",
    "swarmctl-ca-g1.demo",            # the CA is no identity
    "",
])
def test_common_names_not_of_the_scheme_are_no_identity(cn):
    """Only <role>-<name>[.r<N>].<swarm> with a known role names an identity."""
    assert K.parse_common_name(cn) is None


def test_a_name_of_exactly_32_characters_is_one():
    """The name and swarm pattern is [A-Za-z0-9_-]{1,32}: 32 characters are allowed."""
    name = "a" * 32
    assert K.parse_common_name(f"operator-{name}.{name}") == K.Identity("operator", name, name, 1)
    assert K.identity("operator", name, name).name == name


def test_identity_normalises_vehicle_ids_and_takes_the_swarm_id_range():
    """Vehicle names are swarm ids 1..65535 written in decimal ("007" is vehicle 7)."""
    assert K.identity("vehicle", "007", "demo") == K.Identity("vehicle", "7", "demo", 1)
    assert K.identity("vehicle", 1, "demo").name == "1"
    assert K.identity("vehicle", 65535, "demo").name == "65535"
    for bad in ("0", "65536", "x1"):
        with pytest.raises(K.KeyError_) as e:
            K.identity("vehicle", bad, "demo")
        assert str(e.value) == f"vehicle id {bad!r} is not an integer 1..65535"
    assert K.identity("operator", "007", "demo").name == "007"   # only vehicles are ids


def test_identity_refuses_unknown_roles_and_unsafe_names_in_one_line():
    with pytest.raises(K.KeyError_) as e:
        K.identity("pilot", "a", "demo")
    assert str(e.value) == "role 'pilot' is not one of vehicle, operator, observer, router"
    with pytest.raises(K.KeyError_) as e:
        K.identity("operator", "a b", "demo")
    assert str(e.value) == "operator name 'a b' is not [A-Za-z0-9_-]{1,32}"
    with pytest.raises(K.KeyError_) as e:
        K.identity("operator", "a", "de.mo")
    assert str(e.value) == "swarm name 'de.mo' is not [A-Za-z0-9_-]{1,32}"
    assert isinstance(e.value, K.ConfigError)       # the CLI's one-line error


# ------------------------------------------------------------------ certificates
def test_the_ca_is_a_self_signed_p256_ca_named_by_generation(ca):
    """CN swarmctl-ca-g<generation>.<swarm>; a CA that signs certificates only
    (path length 0), valid from 5 minutes ago for the given days."""
    key, cert = ca
    assert K.common_name_of(cert) == "swarmctl-ca-g1.demo"
    assert cert.issuer == cert.subject
    cert.verify_directly_issued_by(cert)
    assert isinstance(key.curve, ec.SECP256R1)
    bc = cert.extensions.get_extension_for_class(x509.BasicConstraints)
    assert bc.critical and bc.value.ca and bc.value.path_length == 0
    ku = cert.extensions.get_extension_for_class(x509.KeyUsage)
    assert ku.critical and ku.value.key_cert_sign and ku.value.crl_sign
    assert ku.value.digital_signature and not ku.value.key_encipherment
    assert not ku.value.content_commitment and not ku.value.data_encipherment
    assert not ku.value.key_agreement
    ski = cert.extensions.get_extension_for_class(x509.SubjectKeyIdentifier)
    assert ski.value == x509.SubjectKeyIdentifier.from_public_key(key.public_key())
    assert not ski.critical
    life = cert.not_valid_after_utc - cert.not_valid_before_utc
    assert life == dt.timedelta(days=3650, minutes=5)
    now = K.now_utc()
    assert dt.timedelta(minutes=4) < now - cert.not_valid_before_utc < dt.timedelta(minutes=6)
    _, short = K.make_ca("demo", 3, days=2)
    assert K.common_name_of(short) == "swarmctl-ca-g3.demo"
    assert short.not_valid_after_utc - short.not_valid_before_utc == dt.timedelta(days=2, minutes=5)


def test_an_identity_certificate_serves_both_tls_ends_and_names_its_hosts(ca):
    """Every peer listens and connects: server and client auth; the names it may be
    reached by are its common name, localhost, 127.0.0.1 and the hosts given (IP
    addresses as IPs, the rest as DNS names); signed by the CA (its key id); 365 days."""
    ca_key, ca_cert = ca
    who = K.Identity("vehicle", "4", "demo", 2)
    key, cert = K.issue(ca_key, ca_cert, who, hosts=("10.0.0.7", "gcs.local"))
    cert.verify_directly_issued_by(ca_cert)
    assert isinstance(key.curve, ec.SECP256R1)
    assert key.public_key().public_numbers() == cert.public_key().public_numbers()
    assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == "vehicle-4.r2.demo"
    assert cert.issuer == ca_cert.subject
    san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName)
    assert not san.critical
    assert san.value.get_values_for_type(x509.DNSName) == ["vehicle-4.r2.demo", "localhost",
                                                          "gcs.local"]
    assert san.value.get_values_for_type(x509.IPAddress) == [ipaddress.ip_address("127.0.0.1"),
                                                            ipaddress.ip_address("10.0.0.7")]
    eku = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage)
    assert list(eku.value) == [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
    assert not eku.critical
    bc = cert.extensions.get_extension_for_class(x509.BasicConstraints)
    assert bc.critical and not bc.value.ca and bc.value.path_length is None
    aki = cert.extensions.get_extension_for_class(x509.AuthorityKeyIdentifier)
    assert not aki.critical
    assert aki.value.key_identifier == x509.SubjectKeyIdentifier.from_public_key(
        ca_key.public_key()).digest
    assert cert.not_valid_after_utc - cert.not_valid_before_utc == dt.timedelta(days=365, minutes=5)
    now = K.now_utc()
    assert dt.timedelta(minutes=4) < now - cert.not_valid_before_utc < dt.timedelta(minutes=6)
    _, short = K.issue(ca_key, ca_cert, who, days=1)
    assert short.not_valid_after_utc - short.not_valid_before_utc == dt.timedelta(days=1, minutes=5)
    _, other = K.issue(ca_key, ca_cert, who)
    assert other.serial_number != cert.serial_number     # random serials


def test_a_certificate_without_common_name_has_none(ca):
    ca_key, ca_cert = ca
    now = K.now_utc()
    cert = (x509.CertificateBuilder().subject_name(x509.Name([]))
            .issuer_name(ca_cert.subject).public_key(ca_key.public_key()).serial_number(1)
            .not_valid_before(now).not_valid_after(now + dt.timedelta(days=1))
            .sign(ca_key, K.hashes.SHA256()))
    assert K.common_name_of(cert) is None


def test_loading_names_the_file_and_what_is_wrong_with_it(tmp_path, ca):
    missing = tmp_path / "nope.pem"
    with pytest.raises(K.KeyError_) as e:
        K.load_cert(missing)
    assert str(e.value) == f"{missing}: cannot read: No such file or directory"
    with pytest.raises(K.KeyError_) as e:
        K.load_key(missing)
    assert str(e.value) == f"{missing}: cannot read: No such file or directory"
    junk = tmp_path / "junk.pem"
    junk.write_text("not pem\n")
    with pytest.raises(K.KeyError_) as e:
        K.load_cert(junk)
    assert str(e.value) == f"{junk}: not a PEM certificate"
    with pytest.raises(K.KeyError_) as e:
        K.load_key(junk)
    assert str(e.value) == f"{junk}: not an unencrypted PEM private key"
    p = tmp_path / "ca.pem"
    p.write_bytes(K._pem_cert(ca[1]))
    assert K.load_cert(p) == ca[1]
    p = tmp_path / "ca.key"
    p.write_bytes(K._pem_key(ca[0]))
    assert K.load_key(p).private_numbers() == ca[0].private_numbers()


def test_files_are_written_whole_with_their_modes(tmp_path):
    """Secrets 0600, public files 0644, whatever was there before; no .tmp left."""
    p = tmp_path / "f"
    p.write_bytes(b"old")
    os.chmod(p, 0o666)
    K._write(p, b"secret", secret=True)
    assert p.read_bytes() == b"secret" and stat.S_IMODE(os.stat(p).st_mode) == 0o600
    K._write(p, b"public", secret=False)
    assert p.read_bytes() == b"public" and stat.S_IMODE(os.stat(p).st_mode) == 0o644
    K._write(p, b"x", secret=False)
    assert p.read_bytes() == b"x"                  # truncated, not overwritten in place
    assert sorted(x.name for x in tmp_path.iterdir()) == ["f"]


# ------------------------------------------------------------------ roster
def test_the_roster_lists_common_names_by_role_and_vehicles_by_id(kd):
    r = K.load_roster(kd / K.ROSTER)
    assert (r.swarm, r.generation, r.revoked) == ("demo", 1, [])
    assert r.common_names("vehicle") == ["vehicle-1.demo", "vehicle-2.demo"]
    assert r.common_names("operator") == ["operator-alice.demo"]
    assert r.common_names("router") == ["router-gcs.demo"]
    assert r.common_names("observer") == ["observer-eve.demo"]
    assert r.vehicle_cns() == {1: "vehicle-1.demo", 2: "vehicle-2.demo"}
    cert = K.load_cert(kd / "vehicle-1.pem")
    assert r.identities["vehicle-1"] == {"role": "vehicle", "cn": "vehicle-1.demo",
                                         "serial": format(cert.serial_number, "x"), "issue": 1}


def test_the_roster_admits_the_current_certificate_of_an_identity_only(kd, ca):
    """Same common name and serial as the roster's entry, of this swarm."""
    r = K.load_roster(kd / K.ROSTER)
    cert = K.load_cert(kd / "vehicle-1.pem")
    assert r.admits(cert) == K.Identity("vehicle", "1", "demo", 1)
    other_swarm = K.Roster("other", identities=dict(r.identities))
    assert other_swarm.admits(cert) is None
    renamed = K.Roster("demo", identities={"vehicle-1": {**r.identities["vehicle-1"],
                                                         "cn": "vehicle-1.r2.demo"}})
    assert renamed.admits(cert) is None
    reserialed = K.Roster("demo", identities={"vehicle-1": {**r.identities["vehicle-1"],
                                                            "serial": "1"}})
    assert reserialed.admits(cert) is None
    assert K.Roster("demo").admits(cert) is None
    assert r.admits(ca[1]) is None                      # the CA's CN is no identity


def test_the_roster_file_is_sorted_json_with_its_schema(kd):
    text = (kd / K.ROSTER).read_text()
    d = json.loads(text)
    assert d["schema"] == "swarmctl.keys/1"
    assert (d["swarm"], d["generation"], d["revoked"]) == ("demo", 1, [])
    assert text.endswith("}\n") and text.startswith('{\n "generation": 1,\n "identities": {')
    r = K.Roster("s", 4, {"a": {"x": 1}}, [{"cn": "c"}])
    assert r.to_json() == ('{\n "generation": 4,\n "identities": {\n  "a": {\n   "x": 1\n  }\n },'
                           '\n "revoked": [\n  {\n   "cn": "c"\n  }\n ],\n "schema": '
                           '"swarmctl.keys/1",\n "swarm": "s"\n}\n')


def _roster_file(tmp_path, d) -> str:
    p = tmp_path / "swarm.json"
    p.write_text(d if isinstance(d, str) else json.dumps(d))
    return p


GOOD = {"schema": "swarmctl.keys/1", "swarm": "s", "generation": 2,
        "identities": {"vehicle-1": {"role": "vehicle", "cn": "vehicle-1.s", "serial": "ab"}}}


def test_a_roster_file_loads_with_revocations_optional(tmp_path):
    r = K.load_roster(_roster_file(tmp_path, GOOD))
    assert (r.swarm, r.generation, r.revoked) == ("s", 2, [])
    assert r.identities == GOOD["identities"]
    r = K.load_roster(_roster_file(tmp_path, {**GOOD, "revoked": None}))
    assert r.revoked == []
    r = K.load_roster(_roster_file(tmp_path, {**GOOD, "revoked": [{"cn": "x"}]}))
    assert r.revoked == [{"cn": "x"}]


@pytest.mark.parametrize("d, why", [
    ("{", "not JSON: "),
    ([], "not a swarmctl key roster (schema swarmctl.keys/1)"),
    ({**GOOD, "schema": "swarmctl.keys/2"}, "not a swarmctl key roster (schema swarmctl.keys/1)"),
    ({k: v for k, v in GOOD.items() if k != "generation"}, "malformed roster ('generation')"),
    ({**GOOD, "generation": "two"}, "malformed roster (invalid literal"),
    ({**GOOD, "identities": {"v": {"role": "pilot", "cn": "c", "serial": "1"}}},
     "malformed roster (v)"),
    ({**GOOD, "identities": {"v": {"role": "vehicle", "cn": 1, "serial": "1"}}},
     "malformed roster (v)"),
    ({**GOOD, "identities": {"v": {"role": "vehicle", "cn": "c", "serial": 1}}},
     "malformed roster (v)"),
    ({**GOOD, "identities": {"v": {"role": "vehicle", "serial": "1"}}}, "malformed roster (v)"),
    ({**GOOD, "identities": {"v": {"role": "vehicle", "cn": "c"}}}, "malformed roster (v)"),
    ({**GOOD, "identities": {"v": "vehicle"}}, "malformed roster (v)"),
])
def test_a_roster_file_that_cannot_be_used_is_one_line_naming_it(tmp_path, d, why):
    p = _roster_file(tmp_path, d)
    with pytest.raises(K.KeyError_) as e:
        K.load_roster(p)
    assert str(e.value).startswith(f"{p}: {why}"), str(e.value)


def test_an_unreadable_roster_says_so(tmp_path):
    p = tmp_path / "swarm.json"
    with pytest.raises(K.KeyError_) as e:
        K.load_roster(p)
    assert str(e.value) == f"{p}: cannot read the roster: No such file or directory"


# ------------------------------------------------------------------ key directories
def test_init_writes_the_ca_each_pair_and_the_roster_in_a_private_directory(kd):
    assert stat.S_IMODE(os.stat(kd).st_mode) == 0o700
    names = sorted(p.name for p in kd.iterdir())
    assert names == ["ca.key", "ca.pem", "observer-eve.key", "observer-eve.pem",
                     "operator-alice.key", "operator-alice.pem", "router-gcs.key",
                     "router-gcs.pem", "swarm.json", "vehicle-1.key", "vehicle-1.pem",
                     "vehicle-2.key", "vehicle-2.pem"]
    for p in kd.iterdir():
        mode = stat.S_IMODE(os.stat(p).st_mode)
        assert mode == (0o600 if p.suffix == ".key" else 0o644), p
    assert K.common_name_of(K.load_cert(kd / "ca.pem")) == "swarmctl-ca-g1.demo"
    r = K.load_roster(kd / K.ROSTER)
    assert sorted(r.identities) == ["observer-eve", "operator-alice", "router-gcs",
                                    "vehicle-1", "vehicle-2"]


def test_init_refuses_a_directory_holding_keys_unless_forced_and_needs_an_operator(kd, tmp_path):
    with pytest.raises(K.KeyError_) as e:
        K.init_dir(kd, "demo", [1], ["alice"])
    assert str(e.value) == (f"{kd}: already holds a swarm's keys (swarm.json); `swarmctl keys add` "
                            f"issues more, `swarmctl keys rotate` makes a new CA generation")
    r = K.init_dir(kd, "demo", [3], ["bob"], generation=5, force=True)
    assert (r.generation, sorted(r.identities)) == (5, ["operator-bob", "vehicle-3"])
    assert K.common_name_of(K.load_cert(kd / "ca.pem")) == "swarmctl-ca-g5.demo"
    with pytest.raises(K.KeyError_) as e:
        K.init_dir(tmp_path / "new", "demo", [1], [], ["eve"])
    assert str(e.value) == "--operators: at least one operator (nobody could command the swarm)"
    assert not (tmp_path / "new").exists()
    with pytest.raises(K.KeyError_, match="vehicle id '0'"):
        K.init_dir(tmp_path / "new", "demo", [0], ["alice"])


def test_init_issues_hosts_into_every_certificate(tmp_path):
    d = tmp_path / "k"
    K.init_dir(d, "demo", [1], ["alice"], hosts=("10.1.1.1",))
    for ident in ("vehicle-1", "operator-alice"):
        san = K.load_cert(d / f"{ident}.pem").extensions.get_extension_for_class(
            x509.SubjectAlternativeName)
        assert ipaddress.ip_address("10.1.1.1") in san.value.get_values_for_type(x509.IPAddress)


def test_add_issues_a_new_identity_and_reissues_with_the_next_common_name(kd):
    """A new identity is issue 1; issuing it again revokes the old certificate and names
    the new one .r2, then .r3; a revoked identity issued again continues the count."""
    who = K.add(kd, "operator", "carol", hosts=("10.2.2.2",))
    assert who == K.Identity("operator", "carol", "demo", 1)
    r = K.load_roster(kd / K.ROSTER)
    assert r.identities["operator-carol"]["cn"] == "operator-carol.demo"
    san = K.load_cert(kd / "operator-carol.pem").extensions.get_extension_for_class(
        x509.SubjectAlternativeName)
    assert ipaddress.ip_address("10.2.2.2") in san.value.get_values_for_type(x509.IPAddress)
    first = r.identities["vehicle-1"]
    assert K.add(kd, "vehicle", "1").common_name == "vehicle-1.r2.demo"
    r = K.load_roster(kd / K.ROSTER)
    assert r.revoked == [{"ident": "vehicle-1", "cn": "vehicle-1.demo", "serial": first["serial"]}]
    assert r.identities["vehicle-1"]["issue"] == 2
    assert r.admits(K.load_cert(kd / "vehicle-1.pem")).issue == 2
    assert K.add(kd, "vehicle", "1").common_name == "vehicle-1.r3.demo"
    K.revoke(kd, "vehicle-1")
    assert K.add(kd, "vehicle", "1").common_name == "vehicle-1.r4.demo"
    # entries of older rosters carry no issue: it is read from the common name
    r = K.load_roster(kd / K.ROSTER)
    r.identities["vehicle-2"] = {k: v for k, v in r.identities["vehicle-2"].items()
                                 if k != "issue"}
    r.identities["vehicle-2"]["cn"] = "vehicle-2.r6.demo"
    (kd / K.ROSTER).write_text(r.to_json())
    assert K.add(kd, "vehicle", "2").issue == 7


def test_add_needs_the_ca_key_and_a_valid_identity(kd):
    (kd / "ca.key").unlink()
    with pytest.raises(K.KeyError_) as e:
        K.add(kd, "operator", "carol")
    assert str(e.value) == f"{kd}: no ca.key here (issuing needs the CA's private key)"


def test_revoke_drops_the_identity_lists_its_serial_and_deletes_its_key(kd):
    entry = K.load_roster(kd / K.ROSTER).identities["operator-alice"]
    rec = K.revoke(kd, "operator-alice")
    assert rec == {"ident": "operator-alice", "cn": "operator-alice.demo",
                   "serial": entry["serial"], "issue": 1}
    r = K.load_roster(kd / K.ROSTER)
    assert "operator-alice" not in r.identities and r.revoked == [rec]
    assert not (kd / "operator-alice.key").exists() and (kd / "operator-alice.pem").exists()
    with pytest.raises(K.KeyError_) as e:
        K.revoke(kd, "operator-alice")
    assert str(e.value) == (f"'operator-alice' is not an identity of {kd / K.ROSTER} "
                            f"(known: observer-eve, router-gcs, vehicle-1, vehicle-2)")
    for ident in ("observer-eve", "router-gcs", "vehicle-1", "vehicle-2"):
        K.revoke(kd, ident)
    with pytest.raises(K.KeyError_, match=r"\(known: none\)$"):
        K.revoke(kd, "vehicle-1")


def test_revoke_of_an_entry_without_issue_records_issue_1(kd):
    r = K.load_roster(kd / K.ROSTER)
    del r.identities["vehicle-2"]["issue"]
    (kd / K.ROSTER).write_text(r.to_json())
    assert K.revoke(kd, "vehicle-2")["issue"] == 1


def test_rotate_reissues_every_admitted_identity_under_a_new_ca_generation(kd):
    """New CA (generation + 1), the same identities, revocations cleared, hosts given."""
    old_ca = K.load_cert(kd / "ca.pem")
    K.add(kd, "vehicle", "12")
    K.add(kd, "vehicle", "2")                   # vehicle-2.r2, the first one revoked
    K.revoke(kd, "observer-eve")
    r = K.rotate(kd, hosts=("10.3.3.3",))
    assert r.generation == 2 and r.revoked == []
    assert sorted(r.identities) == ["operator-alice", "router-gcs", "vehicle-1", "vehicle-12",
                                    "vehicle-2"]
    assert r.common_names("vehicle") == ["vehicle-1.demo", "vehicle-12.demo", "vehicle-2.demo"]
    ca = K.load_cert(kd / "ca.pem")
    assert K.common_name_of(ca) == "swarmctl-ca-g2.demo" and ca != old_ca
    for ident in r.identities:
        cert = K.load_cert(kd / f"{ident}.pem")
        cert.verify_directly_issued_by(ca)
        assert ipaddress.ip_address("10.3.3.3") in cert.extensions.get_extension_for_class(
            x509.SubjectAlternativeName).value.get_values_for_type(x509.IPAddress)
    assert K.load_roster(kd / K.ROSTER).generation == 2


@pytest.mark.parametrize("text, ids", [
    ("1-3,5", [1, 2, 3, 5]), ("7", [7]), (" 2 , 1 ", [1, 2]), ("3-3", [3]),
    ("1-2,2-3", [1, 2, 3]), ("10-12", [10, 11, 12]),
])
def test_vehicle_ranges(text, ids):
    assert K.parse_range(text) == ids


@pytest.mark.parametrize("text, why", [
    ("a", "expected ids like 1-3 or 1,2,5"), ("1-", "expected ids like 1-3 or 1,2,5"),
    ("-2", "expected ids like 1-3 or 1,2,5"), ("1-b", "expected ids like 1-3 or 1,2,5"),
    ("", "expected ids like 1-3 or 1,2,5"), ("3-1", "range 3-1 runs backwards"),
])
def test_vehicle_ranges_refused(text, why):
    with pytest.raises(K.KeyError_) as e:
        K.parse_range(text)
    assert str(e.value) == f"--vehicles {text!r}: {why}"


def test_rotate_keeps_names_with_hyphens_whole(tmp_path):
    """Names may hold hyphens (operator-al-ice is operator "al-ice"): rotated as such."""
    d = tmp_path / "k"
    K.init_dir(d, "demo", [1], ["al-ice"], ["b-o-b"], routers=["g-cs"])
    r = K.rotate(d)
    assert sorted(r.identities) == ["observer-b-o-b", "operator-al-ice", "router-g-cs",
                                    "vehicle-1"]


def test_the_roster_stays_public_after_add_and_revoke_and_a_missing_key_is_no_error(kd):
    """swarm.json is no secret (0644) whatever changed it; revoking an identity whose key
    was already removed from this directory still revokes it."""
    roster = kd / K.ROSTER
    K.add(kd, "operator", "carol")
    assert stat.S_IMODE(os.stat(roster).st_mode) == 0o644
    (kd / "operator-carol.key").unlink()
    assert K.revoke(kd, "operator-carol")["ident"] == "operator-carol"
    assert stat.S_IMODE(os.stat(roster).st_mode) == 0o644


def test_init_makes_the_missing_parent_directories(tmp_path):
    d = tmp_path / "a" / "b" / "keys"
    K.init_dir(d, "demo", [1], ["alice"])
    assert (d / K.ROSTER).is_file()


def test_the_issue_recorded_in_the_roster_counts_before_the_common_names(kd):
    r = K.load_roster(kd / K.ROSTER)
    r.identities["vehicle-2"]["issue"] = 5              # e.g. issues 2-4 made elsewhere
    (kd / K.ROSTER).write_text(r.to_json())
    assert K.add(kd, "vehicle", "2").common_name == "vehicle-2.r6.demo"


def test_a_file_is_created_with_its_final_mode(tmp_path, monkeypatch):
    """A secret is created 0600 (never readable by others, not even before its chmod),
    a public file 0644: with the chmod skipped the modes are already those."""
    monkeypatch.setattr(K.os, "chmod", lambda *a, **kw: None)
    old = os.umask(0o022)
    try:
        K._write(tmp_path / "s", b"x", secret=True)
        K._write(tmp_path / "p", b"x", secret=False)
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(tmp_path / "s").st_mode) == 0o600
    assert stat.S_IMODE(os.stat(tmp_path / "p").st_mode) == 0o644
