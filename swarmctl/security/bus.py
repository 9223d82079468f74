"""What a Zenoh session needs to join a secured swarm: TLS files, its identity and
the access-control rules built from the swarm's roster (pure: dicts and checks,
no Zenoh import; ``swarmctl.bus.session.make_config`` inserts them).

The rules (every host enforces them on what it receives from and sends to each
remote identity; unknown common names get nothing, ``default_permission: deny``),
with ``P = swarmctl/<swarm>``:

| remote identity | may send us | we send it |
| --- | --- | --- |
| ``vehicle-<i>`` | puts on ``P/vehicles/<i>/**`` (and ``P/cells/*/vehicles/<i>/**``); its command queryable ``P/cmd/<i>/**`` and the replies on it | every put; command queries |
| ``operator-*`` | command queries ``P/cmd/**``; puts on ``P/obstacles/**`` and ``P/health`` | every put; replies; our queryables |
| ``observer-*`` | puts on ``P/health`` (a monitor) | every put |
| ``router-*`` | everything on ``P/**`` (it forwards the others' messages, having applied these rules to what it received from them) | everything on ``P/**`` |

Subscriptions (``declare_subscriber``) on ``P/**`` are allowed both ways for
every admitted identity: reading is what every member does.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from . import keys as K

BOTH = ["ingress", "egress"]


@dataclass(frozen=True)
class SecuritySpec:
    """Mutual TLS files and the access-control document of one session."""

    ca: str
    cert: str
    key: str
    identity: str                  # e.g. "operator-alice" (from the certificate)
    swarm: str
    access_control_json: str = ""  # "" = no access control (tests of the agent's own check)

    def tls_config(self) -> dict:
        """``transport.link.tls`` of Zenoh 1.x: the same certificate listens and connects;
        both ends must show a certificate of the swarm CA (``enable_mtls``). The peer's
        host name is not checked (``verify_name_on_connect: false``): any member may
        be a peer, what it may do is decided by its common name."""
        return {"root_ca_certificate": self.ca,
                "listen_certificate": self.cert, "listen_private_key": self.key,
                "connect_certificate": self.cert, "connect_private_key": self.key,
                "enable_mtls": True, "verify_name_on_connect": False}

    def access_control(self) -> dict | None:
        return json.loads(self.access_control_json) if self.access_control_json else None


def build_acl(roster: K.Roster) -> dict:
    """Zenoh 1.x ``access_control`` for ``roster`` (subjects by certificate common name)."""
    p = f"swarmctl/{roster.swarm}"
    rules = [
        {"id": "subscribe", "permission": "allow", "flows": BOTH,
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
    ]
    subjects, policies = [], []
    for vid, cn in sorted(roster.vehicle_cns().items()):
        rules.append({"id": f"vehicle-{vid}", "permission": "allow", "flows": ["ingress"],
                      "messages": ["put", "delete"],
                      "key_exprs": [f"{p}/vehicles/{vid}/**", f"{p}/cells/*/vehicles/{vid}/**"]})
        rules.append({"id": f"vehicle-{vid}-answers", "permission": "allow", "flows": ["ingress"],
                      "messages": ["declare_queryable", "reply"],
                      "key_exprs": [f"{p}/cmd/{vid}/**"]})
        subjects.append({"id": f"vehicle-{vid}", "cert_common_names": [cn]})
        policies.append({"subjects": [f"vehicle-{vid}"],
                         "rules": ["subscribe", "read", "command-vehicles", f"vehicle-{vid}",
                                   f"vehicle-{vid}-answers"]})
    rules.append({"id": "router", "permission": "allow", "flows": BOTH,
                  "messages": ["put", "delete", "declare_subscriber", "query", "declare_queryable",
                               "reply"], "key_exprs": [f"{p}/**"]})
    for role, extra in (("operator", ["operator", "operator-answers", "operator-publishes"]),
                        ("observer", ["observer-publishes"]), ("router", ["router"])):
        cns = roster.common_names(role)
        if cns:
            subjects.append({"id": role, "cert_common_names": cns})
            policies.append({"subjects": [role], "rules": ["subscribe", "read", *extra]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


def _readable(path: Path, what: str) -> Path:
    if not path.is_file():
        raise K.KeyError_(f"{what}: no such file {path}")
    try:
        with open(path, "rb"):
            pass
    except OSError as e:
        raise K.KeyError_(f"{what}: {path} is not readable ({e.strerror or e})") from None
    return path


def from_files(ca: str | Path, cert: str | Path, key: str | Path, roster: str | Path | None = None,
               *, what: str = "bus.security", acl: bool = True) -> SecuritySpec:
    """Checked ``SecuritySpec`` from the three PEM files (and the roster, default
    ``swarm.json`` next to the CA). Errors name the field and the file."""
    ca_p = _readable(Path(ca), f"{what}.ca")
    cert_p = _readable(Path(cert), f"{what}.cert")
    key_p = _readable(Path(key), f"{what}.key")
    roster_p = _readable(Path(roster) if roster else ca_p.parent / K.ROSTER, f"{what}.roster")
    try:
        ca_cert, c = K.load_cert(ca_p), K.load_cert(cert_p)
        k = K.load_key(key_p)
        r = K.load_roster(roster_p)
    except K.KeyError_ as e:
        raise K.KeyError_(f"{what}: {e}") from None
    try:
        c.verify_directly_issued_by(ca_cert)
    except Exception:
        raise K.KeyError_(f"{what}.cert: {cert_p} is not issued by the CA {ca_p}") from None
    if k.public_key().public_numbers() != c.public_key().public_numbers():
        raise K.KeyError_(f"{what}.key: {key_p} is not the private key of {cert_p}")
    who = r.admits(c)
    if who is None:
        raise K.KeyError_(f"{what}.cert: {cert_p} ({K.common_name_of(c)}) is not a current "
                          f"identity of {roster_p}: {_not_admitted_why(r, c)}")
    return SecuritySpec(str(ca_p.resolve()), str(cert_p.resolve()), str(key_p.resolve()),
                        who.ident, r.swarm, json.dumps(build_acl(r)) if acl else "")


def _not_admitted_why(roster: K.Roster, cert) -> str:
    """Why the roster does not admit ``cert``: revoked, replaced, unknown, another swarm."""
    cn = K.common_name_of(cert) or ""
    who = K.parse_common_name(cn)
    serial = format(cert.serial_number, "x")
    if who is None or who.swarm != roster.swarm:
        return f"not a certificate of swarm {roster.swarm}"
    if any(x.get("serial") == serial for x in roster.revoked):
        return f"{who.ident} was revoked (serial {serial})"
    if who.ident in roster.identities:
        return (f"replaced by a newer certificate of {who.ident} "
                f"({roster.identities[who.ident]['cn']})")
    return f"{who.ident} is not in the roster"


def _revoked_in(directory: Path, ident: str) -> str | None:
    """How the roster of a key directory lists ``ident`` as revoked (None: it does not)."""
    try:
        roster = K.load_roster(directory / K.ROSTER)
    except K.KeyError_:
        return None
    if ident in roster.identities:
        return None
    hits = [r for r in roster.revoked if r.get("ident") == ident]
    return None if not hits else f"serial {hits[-1]['serial']}"


def from_dir(directory: str | Path, ident: str, *, acl: bool = True) -> SecuritySpec:
    """``--keys DIR`` with identity ``ident`` (``vehicle-3``, ``operator-alice``)."""
    d = Path(directory)
    if not d.is_dir():
        raise K.KeyError_(f"--keys {d}: no such directory")
    return from_files(d / "ca.pem", d / f"{ident}.pem", d / f"{ident}.key", d / K.ROSTER,
                      what=f"--keys {d} ({ident})", acl=acl)


def pick_identity(directory: str | Path, roles: tuple[str, ...], wanted: str | None = None) -> str:
    """The identity a command uses from ``--keys DIR``: ``wanted`` if given, else the
    only key of one of ``roles`` present in DIR (in the order of ``roles``)."""
    d = Path(directory)
    if wanted:
        if not (d / f"{wanted}.key").exists():
            revoked = _revoked_in(d, wanted)
            if revoked is not None:
                raise K.KeyError_(f"--identity {wanted}: {wanted} is revoked in "
                                  f"{d / K.ROSTER} ({revoked}; `keys revoke` removed its key): "
                                  f"the swarm admits it no more; `swarmctl keys add {d} "
                                  f"{wanted.replace('-', ' ', 1)}` issues a new pair")
            raise K.KeyError_(f"--identity {wanted}: no {wanted}.key in {d}")
        return wanted
    for role in roles:
        found = sorted(p.stem for p in d.glob(f"{role}-*.key"))
        if len(found) == 1:
            return found[0]
        if len(found) > 1:
            raise K.KeyError_(f"--keys {d}: several {role} keys ({', '.join(found)}); "
                              f"choose one with --identity")
    raise K.KeyError_(f"--keys {d}: no {' or '.join(roles)} key here")
