"""Which keys a command uses (``--keys DIR`` / ``--identity`` or the config's
``bus.security``), the endpoints that reach beyond this host, the one warning of an
unsecured bus there, and the keys of ``swarmctl run --keys`` (pure: files only)."""
from __future__ import annotations

import io
import shutil

import pytest

from swarmctl.config import BusSecurityCfg
from swarmctl.security import keys as K
from swarmctl.security import setup as SU


@pytest.fixture(scope="module")
def kd(tmp_path_factory):
    d = tmp_path_factory.mktemp("setup") / "keys"
    K.init_dir(d, "demo", [1, 2], ["alice", "bob"], ["eve"])
    return d


def _err(fn, *a, **kw) -> str:
    with pytest.raises(K.KeyError_) as e:
        fn(*a, **kw)
    return str(e.value)


def test_no_keys_and_no_bus_security_is_an_unsecured_swarm():
    assert SU.resolve(None, None, ("operator",)) is None


def test_keys_dir_gives_the_identity_its_signer_and_the_swarms_verifier(kd):
    s = SU.resolve(str(kd), "vehicle-1", ("vehicle",))
    assert s.identity == "vehicle-1" == s.spec.identity
    assert s.signer.identity == "vehicle-1"
    assert s.signer.cert_pem == (kd / "vehicle-1.pem").read_bytes()
    assert s.verifier.roster.identities == K.load_roster(kd / K.ROSTER).identities
    assert s.verifier.ca_cert == K.load_cert(kd / "ca.pem")
    assert SU.resolve(str(kd), None, ("observer", "operator")).identity == "observer-eve"
    data = SU.resolve(str(kd), "operator-bob", ("operator",)).signer.sign("k", b"{}", now=5.0)
    assert s.verifier.verify("k", data, now=5.0)[0].ident == "operator-bob"


def test_the_identity_must_be_of_a_role_the_command_acts_as_and_the_one_asked_for(kd):
    assert _err(SU.resolve, str(kd), "vehicle-1", ("operator", "observer")) == (
        f"--keys {kd}: the certificate is vehicle-1; this command needs an identity of role "
        f"operator or observer")
    assert _err(SU.resolve, str(kd), "vehicle-2", ("vehicle",), swarm="other") == (
        f"--keys {kd}: the keys are of swarm demo, not other")
    assert SU.resolve(str(kd), "vehicle-2", ("vehicle",), swarm="demo").identity == "vehicle-2"


def test_a_config_key_directory_is_taken_relative_to_the_config(kd, tmp_path):
    cfg_dir = kd.parent
    sec = BusSecurityCfg(keys="keys")
    s = SU.resolve(None, "vehicle-2", ("vehicle",), bus_security=sec,
                   config_path=str(cfg_dir / "x.yaml"))
    assert s.identity == "vehicle-2" and s.spec.ca == str((kd / "ca.pem").resolve())
    s = SU.resolve(None, "vehicle-2", ("vehicle",), bus_security=BusSecurityCfg(keys=str(kd)),
                   config_path="elsewhere/x.yaml")        # an absolute path stays
    assert s.identity == "vehicle-2"
    assert _err(SU.resolve, None, "vehicle-2", ("vehicle",), bus_security=sec,
                config_path=str(tmp_path / "x.yaml")) == (
        f"{tmp_path / 'x.yaml'}: bus.security.keys: no such directory {tmp_path / 'keys'}")
    assert _err(SU.resolve, None, "vehicle-1", ("vehicle",), bus_security=BusSecurityCfg(
        keys=str(tmp_path / "none"))) == (
        f"<config>: bus.security.keys: no such directory {tmp_path / 'none'}")
    assert _err(SU.resolve, None, "vehicle-1", ("operator",), bus_security=BusSecurityCfg(
        keys=str(kd)), config_path="c.yaml") == (
        "c.yaml: bus.security: the certificate is vehicle-1; this command needs an identity "
        "of role operator")
    assert _err(SU.resolve, None, None, ("vehicle",), bus_security=BusSecurityCfg(keys=str(kd)),
                config_path="c.yaml") == (
        f"--keys {kd}: several vehicle keys (vehicle-1, vehicle-2); choose one with --identity")
    # an error of a file in the directory names the config field
    assert _err(SU.resolve, None, "vehicle-9", ("vehicle",), bus_security=BusSecurityCfg(
        keys=str(kd)), config_path="c.yaml") == (
        f"--identity vehicle-9: no vehicle-9.key in {kd}")


def test_config_files_of_one_identity_with_the_roster_next_to_the_ca(kd, tmp_path):
    """ca/cert/key relative to the config; the roster defaults to swarm.json beside
    the CA, and the verifier reads the same roster."""
    shutil.copytree(kd, tmp_path / "k")
    sec = BusSecurityCfg(ca="k/ca.pem", cert="k/operator-alice.pem", key="k/operator-alice.key")
    s = SU.resolve(None, None, ("operator",), bus_security=sec,
                   config_path=str(tmp_path / "x.yaml"))
    assert s.identity == "operator-alice"
    assert s.verifier.roster.swarm == "demo"
    # a roster elsewhere is the one the verifier uses
    r = K.load_roster(tmp_path / "k" / K.ROSTER)
    del r.identities["operator-bob"]
    (tmp_path / "r.json").write_text(r.to_json())
    sec = BusSecurityCfg(ca="k/ca.pem", cert="k/operator-alice.pem", key="k/operator-alice.key",
                         roster="r.json")
    s = SU.resolve(None, "operator-alice", ("operator",), bus_security=sec,
                   config_path=str(tmp_path / "x.yaml"))
    assert "operator-bob" not in s.verifier.roster.identities
    (tmp_path / "k" / K.ROSTER).unlink()                  # only r.json is read
    assert SU.resolve(None, None, ("operator",), bus_security=sec,
                      config_path=str(tmp_path / "x.yaml")).identity == "operator-alice"
    assert _err(SU.resolve, None, "operator-bob", ("operator",), bus_security=sec,
                config_path=str(tmp_path / "x.yaml")) == (
        f"{tmp_path / 'x.yaml'}: bus.security: the certificate is operator-alice; this command "
        f"needs operator-bob")


def test_config_files_relative_to_the_working_directory_without_a_config_path(kd, monkeypatch):
    monkeypatch.chdir(kd)
    sec = BusSecurityCfg(ca="ca.pem", cert="vehicle-1.pem", key="vehicle-1.key")
    assert SU.resolve(None, None, ("vehicle",), bus_security=sec).identity == "vehicle-1"


@pytest.mark.parametrize("ep", [
    "tcp/127.0.0.1:7447", "tcp/127.5.5.5:7447", "udp/[::1]:7447", "tcp/localhost:7447",
    "tcp/LocalHost:7447", "tcp/ip6-localhost:1", "tcp/ip6-loopback:1",
    "tcp/127.0.0.1:7447?iface=lo", "tcp/127.0.0.1:7447#rel=1", "unixsock-stream//tmp/z.sock",
    "unixpipe/z", "serial//dev/ttyUSB0", "vsock/VMADDR_CID_ANY:7447", "", None,
])
def test_loopback_and_local_transports_are_not_exposed(ep):
    assert SU.exposed([ep]) == []


@pytest.mark.parametrize("ep", [
    "tcp/0.0.0.0:7447", "tls/10.0.0.2:7447", "tcp/[::]:7447", "udp/gcs.local:7447",
    "tcp/192.168.1.2:7447?iface=lo", "quic/128.0.0.1:1",
])
def test_anything_else_reaches_beyond_this_host(ep):
    assert SU.exposed([ep]) == [ep]


def test_exposed_keeps_the_order_and_takes_no_endpoints():
    assert SU.exposed(None) == [] and SU.exposed(()) == []
    assert SU.exposed(["tcp/10.0.0.1:1", "tcp/127.0.0.1:1", "tcp/10.0.0.0:2"]) == [
        "tcp/10.0.0.1:1", "tcp/10.0.0.0:2"]


def test_one_warning_line_names_the_command_and_the_exposed_endpoints(kd, capsys):
    out = io.StringIO()
    assert SU.warn_unsecured("agent", ["tcp/0.0.0.0:7447", "tcp/127.0.0.1:1", "tls/10.0.0.2:1"],
                             None, stream=out) is True
    assert out.getvalue() == (
        "swarmctl agent: warning: the Zenoh bus on tcp/0.0.0.0:7447, tls/10.0.0.2:1 is not "
        "secured: anyone who reaches it can publish states and command the swarm (give "
        "--keys DIR or bus.security; docs/security.md)\n")
    assert SU.warn_unsecured("run", ["tcp/127.0.0.1:1"], None, stream=out) is False
    secured = SU.resolve(str(kd), "vehicle-1", ("vehicle",))
    assert SU.warn_unsecured("run", ["tcp/0.0.0.0:1"], secured, stream=out) is False
    assert out.getvalue().count("\n") == 1
    assert SU.warn_unsecured("monitor", ["tcp/0.0.0.0:1"], None) is True    # stderr by default
    err = capsys.readouterr().err
    assert err.startswith("swarmctl monitor: warning: the Zenoh bus on tcp/0.0.0.0:1 is not")


def test_run_keys_check_the_directory_and_swarm_and_give_each_vehicle_its_keys(kd, tmp_path):
    rk = SU.RunKeys(str(kd), "demo")
    v = rk.vehicle(2)
    assert v.identity == "vehicle-2"
    assert rk.hub.identity == "operator-alice"             # the first operator by name
    info = rk.announced()
    assert info["ca_cn"] == "swarmctl-ca-g1.demo" and info["revoked_cns"] == []
    assert info["generation"] == 1 and len(info["ca_sha256"]) == 64
    assert _err(SU.RunKeys, str(tmp_path / "nope"), "demo") == (
        f"--keys {tmp_path / 'nope'}: no such directory")
    assert _err(SU.RunKeys, str(kd), "other") == f"--keys {kd}: the keys are of swarm demo, not other"
    assert _err(lambda: rk.vehicle(7)) == f"--identity vehicle-7: no vehicle-7.key in {kd}"
    d = tmp_path / "k"
    shutil.copytree(kd, d)
    for p in d.glob("operator-*.key"):
        p.unlink()
    assert _err(lambda: SU.RunKeys(str(d), "demo").hub) == (
        f"--keys {d}: no operator key (the run's session publishes obstacles and health as an "
        f"operator)")


def test_local_endpoints_before_an_exposed_one_do_not_hide_it():
    wide = "tcp/0.0.0.0:7447"
    for local in (None, "", "unixsock-stream//tmp/z.sock", "tcp/localhost:1", "tcp/127.0.0.1:1"):
        assert SU.exposed([local, wide]) == [wide], local


def test_the_host_is_read_before_the_endpoints_options_and_only_brackets_are_stripped():
    """Options after ? or # may hold colons (a Windows path): the host is what precedes
    the port. A name merely containing localhost is another host."""
    assert SU.exposed(["tls/127.0.0.1:7447?root_ca_certificate=C:/ca.pem"]) == []
    assert SU.exposed(["tls/127.0.0.1:7447#x=C:/y"]) == []
    assert SU.exposed(["tcp/Xlocalhost:1", "tcp/localhostX:1"]) == ["tcp/Xlocalhost:1",
                                                                    "tcp/localhostX:1"]


def test_errors_of_the_config_files_name_the_config_field(kd, tmp_path):
    shutil.copytree(kd, tmp_path / "k")
    (tmp_path / "k" / "vehicle-1.pem").unlink()
    assert _err(SU.resolve, None, "vehicle-1", ("vehicle",), bus_security=BusSecurityCfg(
        keys="k"), config_path=str(tmp_path / "c.yaml")) == (
        f"{tmp_path / 'c.yaml'}: bus.security.cert: no such file {tmp_path / 'k' / 'vehicle-1.pem'}")
    sec = BusSecurityCfg(ca="k/ca.pem", cert="k/vehicle-1.pem", key="k/vehicle-1.key")
    assert _err(SU.resolve, None, None, ("vehicle",), bus_security=sec,
                config_path=str(tmp_path / "c.yaml")) == (
        f"{tmp_path / 'c.yaml'}: bus.security.cert: no such file {tmp_path / 'k' / 'vehicle-1.pem'}")


def test_the_role_is_what_precedes_the_first_hyphen_of_the_identity(tmp_path):
    d = tmp_path / "k"
    K.init_dir(d, "demo", [1], ["al-ice"])
    s = SU.resolve(str(d), "operator-al-ice", ("operator",))
    assert s.identity == "operator-al-ice"


def test_run_keys_refuse_a_directory_reissued_for_another_swarm_since(kd, tmp_path):
    d = tmp_path / "k"
    shutil.copytree(kd, d)
    rk = SU.RunKeys(str(d), "demo")
    K.init_dir(d, "other", [1], ["alice"], force=True)
    assert _err(lambda: rk.vehicle(1)) == f"--keys {d}: the keys are of swarm other, not demo"
