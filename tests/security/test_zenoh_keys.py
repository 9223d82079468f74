"""Swarm keys, rosters, signed commands and the CLI edge of the bus security
(no sockets: the Zenoh sessions are in test_zenoh_bus.py)."""
from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest
import yaml

from swarmctl import config
from swarmctl.cli.main import main
from swarmctl.security import bus as SB
from swarmctl.security import keys as K
from swarmctl.security.setup import exposed, resolve, warn_unsecured
from swarmctl.security.signing import CommandSigner, CommandVerifier, SignatureRefused

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture()
def kd(tmp_path):
    d = tmp_path / "keys"
    assert main(["keys", "init", str(d), "--swarm", "demo", "--vehicles", "1-3",
                 "--operators", "alice,bob", "--observers", "eve"]) == 0
    return d


def _signer(d, ident):
    return CommandSigner.from_files(d / f"{ident}.pem", d / f"{ident}.key")


def test_init_issues_one_ca_signed_certificate_per_identity_with_private_keys_0600(kd):
    """Each identity's certificate names it (CN <role>-<name>.<swarm>) and is signed by
    the swarm CA; every private key (the CA's too) is readable by its owner only."""
    ca = K.load_cert(kd / "ca.pem")
    roster = K.load_roster(kd / K.ROSTER)
    assert sorted(roster.identities) == ["observer-eve", "operator-alice", "operator-bob",
                                         "vehicle-1", "vehicle-2", "vehicle-3"]
    for ident, entry in roster.identities.items():
        cert = K.load_cert(kd / f"{ident}.pem")
        cert.verify_directly_issued_by(ca)
        assert K.common_name_of(cert) == f"{ident}.demo" == entry["cn"]
        assert roster.admits(cert) == K.parse_common_name(entry["cn"])
    for key in kd.glob("*.key"):
        assert stat.S_IMODE(os.stat(key).st_mode) == 0o600, key


def test_reissue_gets_a_new_common_name_and_the_old_certificate_is_refused(kd):
    """Access control matches common names: a re-issued identity must not share one
    with its revoked certificate, and the roster admits only the current serial."""
    old = K.load_cert(kd / "vehicle-2.pem")
    assert main(["keys", "add", str(kd), "vehicle", "2"]) == 0
    new = K.load_cert(kd / "vehicle-2.pem")
    roster = K.load_roster(kd / K.ROSTER)
    assert K.common_name_of(new) == "vehicle-2.r2.demo"
    assert roster.admits(old) is None and roster.admits(new).ident == "vehicle-2"
    acl = SB.build_acl(roster)
    cns = [cn for s in acl["subjects"] for cn in s["cert_common_names"]]
    assert "vehicle-2.r2.demo" in cns and "vehicle-2.demo" not in cns
    # a second certificate of the current common name, not the one in the roster
    _, twin = K.issue(K.load_key(kd / "ca.key"), K.load_cert(kd / "ca.pem"),
                      K.Identity("vehicle", "2", "demo", 2))
    assert roster.admits(twin) is None


def test_revoked_operator_signature_is_refused_and_it_leaves_the_acl(kd):
    """After `keys revoke`, the agents' roster no longer admits bob: his signed command
    is refused by the verifier and his common name is in no access-control subject."""
    body = b'{"schema": "swarmctl.cmd.request"}'
    key = "swarmctl/demo/cmd/1/stop"
    signed = _signer(kd, "operator-bob").sign(key, body)
    before = CommandVerifier.from_files(kd / "ca.pem", kd / K.ROSTER)
    assert before.verify(key, signed)[0].ident == "operator-bob"
    assert main(["keys", "revoke", str(kd), "operator-bob"]) == 0
    after = CommandVerifier.from_files(kd / "ca.pem", kd / K.ROSTER)
    with pytest.raises(SignatureRefused, match="revoked or replaced"):
        after.verify(key, signed)
    acl = SB.build_acl(K.load_roster(kd / K.ROSTER))
    assert "operator-bob.demo" not in json.dumps(acl["subjects"])
    assert not (kd / "operator-bob.key").exists()


def test_signatures_bind_key_time_and_body(kd):
    """A signed command is refused when replayed on another key, too old, altered,
    unsigned, or signed by a non-operator (vehicle) key."""
    v = CommandVerifier.from_files(kd / "ca.pem", kd / K.ROSTER)
    alice = _signer(kd, "operator-alice")
    key = "swarmctl/demo/cmd/1/stop"
    ok = alice.sign(key, b"{}", now=1000.0)
    assert v.verify(key, ok, now=1001.0) == (K.Identity("operator", "alice", "demo"), b"{}")
    with pytest.raises(SignatureRefused, match="received on"):
        v.verify("swarmctl/demo/cmd/2/stop", ok, now=1001.0)
    with pytest.raises(SignatureRefused, match="replayed"):
        v.verify(key, ok, now=1000.0 + 301)
    env = json.loads(ok)
    env["body"] = "e30K"                        # b"{}\n": another body, same signature
    with pytest.raises(SignatureRefused, match="bad signature"):
        v.verify(key, json.dumps(env).encode(), now=1001.0)
    with pytest.raises(SignatureRefused, match="unsigned"):
        v.verify(key, b'{"schema": "swarmctl.cmd.request/1"}', now=1001.0)
    with pytest.raises(SignatureRefused, match="vehicle-1 may not send commands"):
        v.verify(key, _signer(kd, "vehicle-1").sign(key, b"{}", now=1000.0), now=1001.0)


def test_rotation_makes_every_old_certificate_useless(kd, tmp_path):
    """`keys rotate`: a new CA; a host still holding a generation-1 certificate is
    refused at the edge (not issued by the CA) and would fail the TLS handshake."""
    old_cert, old_key = (kd / "vehicle-1.pem").read_bytes(), (kd / "vehicle-1.key").read_bytes()
    assert main(["keys", "rotate", str(kd)]) == 0
    assert K.load_roster(kd / K.ROSTER).generation == 2
    (tmp_path / "v1.pem").write_bytes(old_cert)
    (tmp_path / "v1.key").write_bytes(old_key)
    with pytest.raises(K.KeyError_, match="not issued by the CA"):
        SB.from_files(kd / "ca.pem", tmp_path / "v1.pem", tmp_path / "v1.key", kd / K.ROSTER)
    SB.from_dir(kd, "vehicle-1")                # the re-issued one is fine


def test_bus_security_errors_name_the_field_and_file(kd, tmp_path):
    """Config edge: bus.security needs keys or ca+cert+key; missing files, a key of
    another certificate and an identity of the wrong role are one line each."""
    tree = yaml.safe_load((ROOT / "configs/paper.yaml").read_text())
    tree["bus"] = {**(tree.get("bus") or {}), "security": {"ca": "ca.pem"}}
    with pytest.raises(config.ConfigError, match="bus.security: give keys"):
        config.from_tree(tree, "x.yaml")
    sec = config.BusSecurityCfg(ca=str(kd / "ca.pem"), cert=str(tmp_path / "nope.pem"),
                                key=str(kd / "vehicle-1.key"))
    with pytest.raises(K.KeyError_, match=r"x.yaml: bus.security.cert: no such file .*nope.pem"):
        resolve(None, "vehicle-1", ("vehicle",), bus_security=sec, config_path="x.yaml")
    sec = config.BusSecurityCfg(ca=str(kd / "ca.pem"), cert=str(kd / "vehicle-1.pem"),
                                key=str(kd / "vehicle-2.key"))
    with pytest.raises(K.KeyError_, match="bus.security.key: .*not the private key"):
        resolve(None, "vehicle-1", ("vehicle",), bus_security=sec, config_path="x.yaml")
    with pytest.raises(K.KeyError_, match="needs an identity of role operator"):
        resolve(kd, "vehicle-1", ("operator",))
    with pytest.raises(K.KeyError_, match="several operator keys"):
        resolve(kd, None, ("operator",))


def test_agent_with_keys_of_another_vehicle_is_one_error_line(kd, capsys):
    """`swarmctl agent --vehicle 3 --keys DIR` without vehicle-3's key: exit 2, one
    line, nothing opened."""
    (kd / "vehicle-3.key").unlink()
    rc = main(["agent", "--config", str(ROOT / "configs/paper-6dof.yaml"), "--vehicle", "3",
               "--mavlink", "udpin:127.0.0.1:14999", "--keys", str(kd)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "vehicle-3" in err[0], err


def test_run_with_single_identity_files_but_no_key_directory_is_one_error_line(kd, tmp_path,
                                                                               capsys):
    """`swarmctl run` flies every vehicle's identity, so a config whose bus.security names
    one identity's files (ca/cert/key) and no key directory is refused in one line, exit 2,
    before anything starts (it was a NameError traceback)."""
    rc = main(["run", str(ROOT / "configs/paper-6dof.yaml"), "--out", str(tmp_path / "out"),
               "--set", f"bus.security.ca={kd / 'ca.pem'}",
               "--set", f"bus.security.cert={kd / 'operator-alice.pem'}",
               "--set", f"bus.security.key={kd / 'operator-alice.key'}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "needs a key directory" in err[0], err
    assert not (tmp_path / "out").exists()


def test_one_warning_for_a_bus_beyond_loopback_without_keys(kd, capsys):
    """Zero configuration stays quiet on loopback; a listen/connect endpoint off this
    host without keys is one warning line; with keys, none."""
    assert exposed(["tcp/127.0.0.1:7447", "tcp/localhost:1", "tcp/[::1]:2", None]) == []
    assert exposed(["tcp/0.0.0.0:7447", "tls/10.0.0.2:7447"]) == ["tcp/0.0.0.0:7447",
                                                                   "tls/10.0.0.2:7447"]
    assert not warn_unsecured("agent", ["tcp/127.0.0.1:7447"], None)
    assert warn_unsecured("agent", ["tcp/0.0.0.0:7447", "tcp/127.0.0.1:1"], None)
    secured = resolve(kd, "vehicle-1", ("vehicle",))
    assert not warn_unsecured("agent", ["tcp/0.0.0.0:7447"], secured)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "warning" in err[0] and "tcp/0.0.0.0:7447" in err[0]
