"""Operator commands signed with the operator's key, verified by the agent against the
swarm CA and roster (pure: bytes in, bytes or an identity out).

Zenoh's access control already refuses command queries from anyone but an
operator certificate; the signature is the second lock, held by the agent
itself (it holds when a router or a misconfigured host forwards what it
should not), and it names *who* sent a command: the agent's events record
the verified identity, never a self-declared one.

Envelope (UTF-8 JSON, the query's payload)::

    {"schema": "swarmctl.signed/1", "cert": PEM, "t": unix seconds, "key": query key,
     "body": base64(CommandRequest JSON), "sig": base64(ECDSA-P256-SHA256)}

signed over ``schema \\n key \\n t \\n body``: a signature binds the command to the
key it was sent on (a ``land`` for vehicle 1 is not a ``land`` for vehicle 2)
and to its time (older than ``max_age_s``, or from the future by as much, is
refused: hosts need clocks within that of each other).
"""
from __future__ import annotations

import base64
import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes
from cryptography.hazmat.primitives.asymmetric import ec

from . import keys as K

SCHEMA = "swarmctl.signed/1"
MAX_AGE_S = 300.0


class SignatureRefused(ValueError):
    """A command whose envelope, certificate or signature does not hold; the message says why."""


def _signed_bytes(key: str, t: float, body: bytes) -> bytes:
    return b"\n".join([SCHEMA.encode(), key.encode(), repr(float(t)).encode(), body])


@dataclass(frozen=True)
class CommandSigner:
    """Signs command payloads with one identity's key."""

    cert_pem: bytes
    private_key: object
    identity: str

    @classmethod
    def from_files(cls, cert: str | Path, key: str | Path) -> "CommandSigner":
        c = K.load_cert(cert)
        ident = K.parse_common_name(K.common_name_of(c) or "")
        return cls(Path(cert).read_bytes(), K.load_key(key), ident.ident if ident else "?")

    def sign(self, key: str, body: bytes, now: float | None = None) -> bytes:
        t = time.time() if now is None else float(now)
        sig = self.private_key.sign(_signed_bytes(key, t, body), ec.ECDSA(hashes.SHA256()))
        return json.dumps({"schema": SCHEMA, "cert": self.cert_pem.decode(), "t": t, "key": key,
                           "body": base64.b64encode(body).decode(),
                           "sig": base64.b64encode(sig).decode()}).encode()


@dataclass
class CommandVerifier:
    """Checks envelopes: certificate of the CA, current in the roster, an operator's,
    signature over the key and time. Verified certificates are cached by digest."""

    ca_cert: x509.Certificate
    roster: K.Roster
    roles: tuple[str, ...] = ("operator",)
    max_age_s: float = MAX_AGE_S
    _known: dict[bytes, K.Identity] = field(default_factory=dict, repr=False)

    @classmethod
    def from_files(cls, ca: str | Path, roster: str | Path) -> "CommandVerifier":
        return cls(K.load_cert(ca), K.load_roster(roster))

    def verify(self, key: str, data: bytes, now: float | None = None) -> tuple[K.Identity, bytes]:
        """(sender, command body) of a signed payload received on ``key``."""
        try:
            env = json.loads(data)
        except ValueError:
            env = None
        if not isinstance(env, dict) or env.get("schema") != SCHEMA:
            raise SignatureRefused("unsigned command (this swarm takes commands signed by an "
                                   "operator's key)")
        try:
            cert_pem = str(env["cert"]).encode()
            t = float(env["t"])
            skey = str(env["key"])
            body = base64.b64decode(str(env["body"]), validate=True)
            sig = base64.b64decode(str(env["sig"]), validate=True)
        except (KeyError, TypeError, ValueError):
            raise SignatureRefused("malformed signed envelope") from None
        who = self._identity(cert_pem)
        if skey != key:
            raise SignatureRefused(f"signed for {skey!r}, received on {key!r}")
        now = time.time() if now is None else now
        if not math.isfinite(t) or abs(now - t) > self.max_age_s:
            raise SignatureRefused(f"signed {now - t:.0f} s from now (more than "
                                   f"{self.max_age_s:.0f} s: replayed, or clocks apart)")
        try:
            cert = x509.load_pem_x509_certificate(cert_pem)
            cert.public_key().verify(sig, _signed_bytes(skey, t, body), ec.ECDSA(hashes.SHA256()))
        except (InvalidSignature, ValueError, TypeError):
            raise SignatureRefused(f"bad signature (claimed sender {who.ident})") from None
        return who, body

    def _identity(self, cert_pem: bytes) -> K.Identity:
        digest = hashlib.sha256(cert_pem).digest()
        who = self._known.get(digest)
        if who is not None:
            return who
        try:
            cert = x509.load_pem_x509_certificate(cert_pem)
        except ValueError:
            raise SignatureRefused("signer certificate is not PEM") from None
        try:
            cert.verify_directly_issued_by(self.ca_cert)
        except Exception:
            raise SignatureRefused("signer certificate not issued by this swarm's CA") from None
        now = K.now_utc()
        if not cert.not_valid_before_utc <= now <= cert.not_valid_after_utc:
            raise SignatureRefused(f"signer certificate {K.common_name_of(cert)} expired "
                                   f"or not yet valid")
        who = self.roster.admits(cert)
        if who is None:
            raise SignatureRefused(f"signer {K.common_name_of(cert)} is not a current identity "
                                   f"of the swarm (revoked or replaced)")
        if who.role not in self.roles:
            raise SignatureRefused(f"{who.ident} may not send commands (only "
                                   f"{', '.join(r + 's' for r in self.roles)})")
        self._known[digest] = who
        return who
