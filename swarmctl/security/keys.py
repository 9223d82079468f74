"""A swarm's keys: one CA, one certificate + private key per identity, and a roster.

An identity is ``<role>-<name>`` (``vehicle-1``, ``operator-alice``,
``observer-bob``, ``router-gcs``: a Zenoh router between hosts); its certificate's common name is ``<identity>.<swarm>``
(``vehicle-1.demo``), or ``<identity>.r<N>.<swarm>`` when re-issued for the
N-th time, so that a revoked certificate and its replacement never share a
common name (Zenoh's access control matches common names, not serials).

A key directory holds::

    ca.pem  ca.key                 the swarm CA (ca.key: 0600; keep it off the vehicles)
    swarm.json                     roster: swarm, CA generation, identities (cn, serial), revoked
    <identity>.pem <identity>.key  one pair per identity (keys 0600)

The roster is public (no secrets): it is what every host's access control
and command verification is built from. Nothing here opens a socket.
"""
from __future__ import annotations

import datetime as _dt
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from ..config import ConfigError

ROLES = ("vehicle", "operator", "observer", "router")
ROSTER = "swarm.json"
SCHEMA = "swarmctl.keys/1"
_NAME_RE = re.compile(r"^[A-Za-z0-9_-]{1,32}$")
_CN_RE = re.compile(r"^(vehicle|operator|observer|router)-([A-Za-z0-9_-]{1,32})(?:\.r(\d+))?\.([A-Za-z0-9_-]{1,32})$")
DEFAULT_DAYS = 365


class KeyError_(ConfigError):
    """A key directory, roster or identity that cannot be used; the message says why
    (a ``ConfigError``: the CLI prints it as one ``swarmctl: error:`` line, exit 2)."""


@dataclass(frozen=True)
class Identity:
    """Who a certificate speaks for."""

    role: str
    name: str           # vehicle id (decimal) or a person/service name
    swarm: str
    issue: int = 1

    @property
    def ident(self) -> str:
        return f"{self.role}-{self.name}"

    @property
    def common_name(self) -> str:
        reissue = f".r{self.issue}" if self.issue > 1 else ""
        return f"{self.ident}{reissue}.{self.swarm}"


def parse_common_name(cn: str) -> Identity | None:
    """``vehicle-1.r2.demo`` -> Identity(vehicle, 1, demo, 2); None when not one of ours."""
    m = _CN_RE.match(str(cn))
    if m is None:
        return None
    role, name, issue, swarm = m.groups()
    if role == "vehicle" and not name.isdigit():
        return None
    return Identity(role, name, swarm, int(issue or 1))


def identity(role: str, name: str | int, swarm: str) -> Identity:
    """Checked constructor (names key-safe, vehicle names decimal ids)."""
    role, name = str(role), str(name)
    if role not in ROLES:
        raise KeyError_(f"role {role!r} is not one of {', '.join(ROLES)}")
    if not _NAME_RE.match(name):
        raise KeyError_(f"{role} name {name!r} is not [A-Za-z0-9_-]{{1,32}}")
    if role == "vehicle" and not (name.isdigit() and 1 <= int(name) <= 65535):   # swarm ids
        raise KeyError_(f"vehicle id {name!r} is not an integer 1..65535")
    if not _NAME_RE.match(str(swarm)):
        raise KeyError_(f"swarm name {swarm!r} is not [A-Za-z0-9_-]{{1,32}}")
    return Identity(role, str(int(name)) if role == "vehicle" else name, str(swarm))


# ------------------------------------------------------------------ roster
@dataclass
class Roster:
    """``swarm.json``: which identities the swarm admits (one current certificate each)."""

    swarm: str
    generation: int = 1
    identities: dict[str, dict] = field(default_factory=dict)   # ident -> {role, cn, serial, issue}
    revoked: list[dict] = field(default_factory=list)           # {ident, cn, serial}

    def common_names(self, role: str) -> list[str]:
        return sorted(v["cn"] for v in self.identities.values() if v["role"] == role)

    def vehicle_cns(self) -> dict[int, str]:
        return {int(k.split("-", 1)[1]): v["cn"] for k, v in self.identities.items()
                if v["role"] == "vehicle"}

    def admits(self, cert: x509.Certificate) -> Identity | None:
        """The identity of ``cert`` if it is the current certificate of an admitted
        identity (same common name and serial), else None (unknown, revoked, replaced)."""
        cn = common_name_of(cert)
        ident = parse_common_name(cn or "")
        if ident is None or ident.swarm != self.swarm:
            return None
        entry = self.identities.get(ident.ident)
        if entry is None or entry["cn"] != cn or entry["serial"] != format(cert.serial_number, "x"):
            return None
        return ident

    def to_json(self) -> str:
        return json.dumps({"schema": SCHEMA, "swarm": self.swarm, "generation": self.generation,
                           "identities": self.identities, "revoked": self.revoked},
                          indent=1, sort_keys=True) + "\n"


def load_roster(path: str | Path) -> Roster:
    p = Path(path)
    try:
        d = json.loads(p.read_text())
    except OSError as e:
        raise KeyError_(f"{p}: cannot read the roster: {e.strerror or e}") from None
    except ValueError as e:
        raise KeyError_(f"{p}: not JSON: {e}") from None
    if not isinstance(d, dict) or d.get("schema") != SCHEMA:
        raise KeyError_(f"{p}: not a swarmctl key roster (schema {SCHEMA})")
    try:
        r = Roster(str(d["swarm"]), int(d["generation"]), dict(d["identities"]),
                   list(d.get("revoked") or []))
        for k, v in r.identities.items():
            if not (isinstance(v, dict) and v.get("role") in ROLES and isinstance(v.get("cn"), str)
                    and isinstance(v.get("serial"), str)):
                raise ValueError(k)
    except (KeyError, TypeError, ValueError) as e:
        raise KeyError_(f"{p}: malformed roster ({e})") from None
    return r


# ------------------------------------------------------------------ certificates
def common_name_of(cert: x509.Certificate) -> str | None:
    attrs = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return str(attrs[0].value) if attrs else None


def now_utc() -> _dt.datetime:
    return _dt.datetime.now(_dt.timezone.utc)


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def make_ca(swarm: str, generation: int, days: int = 10 * DEFAULT_DAYS
            ) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A self-signed P-256 CA for ``swarm`` (CN ``swarmctl-ca-g<generation>.<swarm>``)."""
    key = ec.generate_private_key(ec.SECP256R1())
    subject = _name(f"swarmctl-ca-g{generation}.{swarm}")
    now = now_utc()
    cert = (x509.CertificateBuilder().subject_name(subject).issuer_name(subject)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - _dt.timedelta(minutes=5))
            .not_valid_after(now + _dt.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                         content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=False,
                                         encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()),
                           critical=False)
            .sign(key, hashes.SHA256()))
    return key, cert


def issue(ca_key: ec.EllipticCurvePrivateKey, ca_cert: x509.Certificate, who: Identity,
          hosts: tuple[str, ...] = (), days: int = DEFAULT_DAYS
          ) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A P-256 certificate for ``who`` signed by the CA, usable as TLS client and
    server (every peer both listens and connects). ``hosts``: extra DNS/IP names."""
    import ipaddress
    key = ec.generate_private_key(ec.SECP256R1())
    sans: list[x509.GeneralName] = [x509.DNSName(who.common_name), x509.DNSName("localhost"),
                                    x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]
    for h in hosts:
        try:
            sans.append(x509.IPAddress(ipaddress.ip_address(h)))
        except ValueError:
            sans.append(x509.DNSName(h))
    now = now_utc()
    cert = (x509.CertificateBuilder().subject_name(_name(who.common_name))
            .issuer_name(ca_cert.subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - _dt.timedelta(minutes=5))
            .not_valid_after(now + _dt.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.SubjectAlternativeName(sans), critical=False)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                  ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()),
                           critical=False)
            .sign(ca_key, hashes.SHA256()))
    return key, cert


def _pem_cert(cert: x509.Certificate) -> bytes:
    return cert.public_bytes(serialization.Encoding.PEM)


def _pem_key(key) -> bytes:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def _write(path: Path, data: bytes, secret: bool) -> None:
    tmp = path.with_name(path.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if secret else 0o644)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.chmod(tmp, 0o600 if secret else 0o644)
    tmp.replace(path)


def load_cert(path: str | Path) -> x509.Certificate:
    p = Path(path)
    try:
        return x509.load_pem_x509_certificate(p.read_bytes())
    except OSError as e:
        raise KeyError_(f"{p}: cannot read: {e.strerror or e}") from None
    except ValueError:
        raise KeyError_(f"{p}: not a PEM certificate") from None


def load_key(path: str | Path):
    p = Path(path)
    try:
        return serialization.load_pem_private_key(p.read_bytes(), password=None)
    except OSError as e:
        raise KeyError_(f"{p}: cannot read: {e.strerror or e}") from None
    except (ValueError, TypeError):
        raise KeyError_(f"{p}: not an unencrypted PEM private key") from None


# ------------------------------------------------------------------ key directories
def init_dir(directory: str | Path, swarm: str, vehicles: list[int], operators: list[str],
             observers: list[str] = (), hosts: tuple[str, ...] = (), generation: int = 1,
             force: bool = False, routers: list[str] = ()) -> Roster:
    """Create a CA and one certificate per identity in ``directory``."""
    d = Path(directory)
    if (d / ROSTER).exists() and not force:
        raise KeyError_(f"{d}: already holds a swarm's keys ({ROSTER}); `swarmctl keys add` "
                        f"issues more, `swarmctl keys rotate` makes a new CA generation")
    whos = ([identity("vehicle", v, swarm) for v in vehicles]
            + [identity("operator", o, swarm) for o in operators]
            + [identity("observer", o, swarm) for o in observers]
            + [identity("router", o, swarm) for o in routers])
    if not any(w.role == "operator" for w in whos):
        raise KeyError_("--operators: at least one operator (nobody could command the swarm)")
    d.mkdir(parents=True, exist_ok=True)
    os.chmod(d, 0o700)
    ca_key, ca_cert = make_ca(swarm, generation)
    _write(d / "ca.key", _pem_key(ca_key), secret=True)
    _write(d / "ca.pem", _pem_cert(ca_cert), secret=False)
    roster = Roster(swarm, generation)
    for w in whos:
        _issue_into(d, roster, ca_key, ca_cert, w, hosts)
    _write(d / ROSTER, roster.to_json().encode(), secret=False)
    return roster


def _issue_into(d: Path, roster: Roster, ca_key, ca_cert, who: Identity, hosts) -> None:
    key, cert = issue(ca_key, ca_cert, who, hosts)
    _write(d / f"{who.ident}.key", _pem_key(key), secret=True)
    _write(d / f"{who.ident}.pem", _pem_cert(cert), secret=False)
    roster.identities[who.ident] = {"role": who.role, "cn": who.common_name,
                                    "serial": format(cert.serial_number, "x"), "issue": who.issue}


def _open_ca(d: Path):
    if not (d / "ca.key").exists():
        raise KeyError_(f"{d}: no ca.key here (issuing needs the CA's private key)")
    return load_key(d / "ca.key"), load_cert(d / "ca.pem"), load_roster(d / ROSTER)


def add(directory: str | Path, role: str, name: str, hosts: tuple[str, ...] = ()) -> Identity:
    """Issue one more identity (or re-issue one: its next certificate gets a new common
    name ``.r<N>``, the old one is revoked)."""
    d = Path(directory)
    ca_key, ca_cert, roster = _open_ca(d)
    who = identity(role, name, roster.swarm)
    previous = [r for r in roster.revoked if r["ident"] == who.ident]
    old = roster.identities.get(who.ident)
    if old is not None:
        roster.revoked.append({"ident": who.ident, "cn": old["cn"], "serial": old["serial"]})
        previous.append(old)
    n = 1 + max([int(p.get("issue") or parse_common_name(p["cn"]).issue) for p in previous] or [0])
    who = Identity(who.role, who.name, who.swarm, n)
    _issue_into(d, roster, ca_key, ca_cert, who, hosts)
    _write(d / ROSTER, roster.to_json().encode(), secret=False)
    return who


def revoke(directory: str | Path, ident: str) -> dict:
    """Drop ``ident`` from the roster (and list its serial as revoked)."""
    d = Path(directory)
    roster = load_roster(d / ROSTER)
    entry = roster.identities.pop(ident, None)
    if entry is None:
        raise KeyError_(f"{ident!r} is not an identity of {d / ROSTER} "
                        f"(known: {', '.join(sorted(roster.identities)) or 'none'})")
    rec = {"ident": ident, "cn": entry["cn"], "serial": entry["serial"],
           "issue": entry.get("issue", 1)}
    roster.revoked.append(rec)
    _write(d / ROSTER, roster.to_json().encode(), secret=False)
    for suffix in (".key",):
        (d / f"{ident}{suffix}").unlink(missing_ok=True)
    return rec


def rotate(directory: str | Path, hosts: tuple[str, ...] = ()) -> Roster:
    """A new CA generation: new CA, every admitted identity re-issued, revocations
    cleared (no certificate of the old CA is trusted any more)."""
    d = Path(directory)
    roster = load_roster(d / ROSTER)
    vehicles = [int(v["cn"].split("-", 1)[1].split(".", 1)[0]) for v in roster.identities.values()
                if v["role"] == "vehicle"]
    people = {r: [k.split("-", 1)[1] for k, v in roster.identities.items() if v["role"] == r]
              for r in ("operator", "observer", "router")}
    return init_dir(d, roster.swarm, sorted(vehicles), people["operator"], people["observer"],
                    hosts, generation=roster.generation + 1, force=True,
                    routers=people["router"])


def parse_range(text: str) -> list[int]:
    """``1-3,5`` -> [1, 2, 3, 5]."""
    out: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        a, sep, b = part.partition("-")
        if not a.isdigit() or (sep and not b.isdigit()):
            raise KeyError_(f"--vehicles {text!r}: expected ids like 1-3 or 1,2,5")
        lo, hi = int(a), int(b) if sep else int(a)
        if hi < lo:
            raise KeyError_(f"--vehicles {text!r}: range {part} runs backwards")
        out.extend(range(lo, hi + 1))
    return sorted(set(out))
