"""Why a secured swarm does not admit an identity, said before or instead of a silence.

Zenoh closes a link whose TLS handshake fails without telling the client why, and
its access control drops what an identity it does not admit sends, silently: an
operator whose certificate is of another CA, or revoked, used to get "connected,
but no vehicle status heard". What can be found out is found out here:

* locally, before connecting: the identity's certificate and the CA's are within
  their validity, and the swarm's own roster (``OUT/zenoh.json`` of a run, when the
  command found the swarm there) names the same CA and does not list the identity as
  revoked;
* by a TLS handshake of our own to a ``tls/`` endpoint, as Zenoh's link makes it (mutual
  TLS, host names not checked): the listener's certificate against our CA, and the
  listener's verdict on ours (a TLS alert).

Every finding is one phrase naming the identity and the file; the caller makes it a
``swarmctl: error:`` line.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import socket
import ssl

from cryptography import x509
from cryptography.hazmat.primitives import serialization

from . import keys as K
from .bus import SecuritySpec


def ca_fingerprint(ca_path: str) -> str:
    """SHA-256 of the CA certificate (DER), hex: what a run announces of its CA."""
    cert = K.load_cert(ca_path)
    return hashlib.sha256(cert.public_bytes(serialization.Encoding.DER)).hexdigest()


def run_security_info(ca_path: str, roster_path: str) -> dict:
    """What a secured run announces in OUT/zenoh.json (public: no key): its CA's
    fingerprint and common name, and the common names its roster revoked."""
    roster = K.load_roster(roster_path)
    return {"ca_sha256": ca_fingerprint(ca_path),
            "ca_cn": K.common_name_of(K.load_cert(ca_path)),
            "generation": roster.generation,
            "revoked_cns": sorted({r["cn"] for r in roster.revoked if r.get("cn")})}


def _validity(cert: x509.Certificate, what: str, now: _dt.datetime) -> str | None:
    start, end = cert.not_valid_before_utc, cert.not_valid_after_utc
    if now < start:
        return f"{what} is not valid before {start:%Y-%m-%d %H:%M} UTC (check this host's clock)"
    if now > end:
        return f"{what} expired on {end:%Y-%m-%d} (re-issue it: `swarmctl keys add` or `keys rotate`)"
    return None


def local_refusal(spec: SecuritySpec, announced: dict | None = None,
                  now: _dt.datetime | None = None) -> str | None:
    """Why the swarm will refuse ``spec``'s identity, from the files alone (None: nothing
    found). ``announced``: the run's ``security`` entry of OUT/zenoh.json."""
    now = now or K.now_utc()
    cert, ca = K.load_cert(spec.cert), K.load_cert(spec.ca)
    cn = K.common_name_of(cert)
    for c, what in ((cert, f"the certificate of {spec.identity} ({spec.cert})"),
                    (ca, f"the CA certificate {spec.ca}")):
        why = _validity(c, what, now)
        if why:
            return why
    if announced:
        theirs = announced.get("ca_sha256")
        if theirs and theirs != ca_fingerprint(spec.ca):
            return (f"{spec.ca} ({K.common_name_of(ca)}) is not the swarm's CA (the run's is "
                    f"{announced.get('ca_cn') or theirs[:16]}): the certificate of "
                    f"{spec.identity} is of another CA or CA generation; get ca.pem, swarm.json "
                    f"and a new pair from the swarm's issuing machine")
        if cn in (announced.get("revoked_cns") or ()):
            return (f"{spec.identity} ({cn}) is revoked in the swarm's roster: its access "
                    f"control admits it no more; `swarmctl keys add DIR "
                    f"{spec.identity.replace('-', ' ', 1)}` on the issuing machine issues a new "
                    f"pair")
    return None


def _host_port(endpoint: str) -> tuple[str, int]:
    addr = endpoint.partition("/")[2].split("?")[0].split("#")[0]
    host, _, port = addr.rpartition(":")
    return host.strip("[]"), int(port)


def _peer_cert(host: str, port: int, spec: SecuritySpec, timeout_s: float) -> x509.Certificate | None:
    """The listener's certificate, fetched without verifying it (to name its issuer)."""
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    ctx.check_hostname = False
    ctx.verify_mode = ssl.CERT_NONE
    ctx.load_cert_chain(spec.cert, spec.key)
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as raw, \
                ctx.wrap_socket(raw) as tls:
            der = tls.getpeercert(binary_form=True)
    except (OSError, ssl.SSLError):
        return None
    return x509.load_der_x509_certificate(der) if der else None


def probe(endpoint: str, spec: SecuritySpec, timeout_s: float = 3.0) -> str | None:
    """Why the TLS listener at ``endpoint`` (``tls/HOST:PORT``) does not admit ``spec``'s
    identity, by a handshake of our own; None when it does (or it cannot be told: the
    endpoint does not answer, which the caller reports as such)."""
    host, port = _host_port(endpoint)
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    ctx.check_hostname = False           # as Zenoh's verify_name_on_connect: false
    ctx.load_verify_locations(spec.ca)
    ctx.load_cert_chain(spec.cert, spec.key)
    try:
        raw = socket.create_connection((host, port), timeout=timeout_s)
    except OSError:
        return None
    with raw:
        try:
            tls = ctx.wrap_socket(raw)
        except ssl.SSLCertVerificationError:
            peer = _peer_cert(host, port, spec, timeout_s)
            ca = K.load_cert(spec.ca)
            shown = ("" if peer is None else
                     f" ({K.common_name_of(peer)}, issued by {peer.issuer.rfc4514_string()}, "
                     f"CA key {_key_id(peer, authority=True)})")
            return (f"the listener at {endpoint} shows a certificate{shown} not issued by your "
                    f"CA {spec.ca} ({K.common_name_of(ca)}, key {_key_id(ca)}): your keys are "
                    f"of another swarm CA or CA generation; get ca.pem, swarm.json and a new "
                    f"pair from the swarm's issuing machine")
        except ssl.SSLError as exc:
            return f"the listener at {endpoint} refused the TLS handshake ({_alert(exc)})"
        except OSError as exc:
            return f"the listener at {endpoint} closed the TLS handshake ({exc})"
        with tls:
            # TLS 1.3: the listener judges our certificate after our Finished and answers
            # with an alert on the first read; a listener that admits us waits for Zenoh
            tls.settimeout(min(timeout_s, 1.0))
            try:
                data = tls.recv(1)
            except (TimeoutError, socket.timeout):
                return None
            except ssl.SSLError as exc:
                return (f"the listener at {endpoint} refused the certificate of "
                        f"{spec.identity} ({_alert(exc)}): not issued by the swarm's CA")
            except OSError as exc:
                return f"the listener at {endpoint} closed the link ({exc})"
            if data == b"":
                return (f"the listener at {endpoint} closed the link after the TLS handshake "
                        f"(it did not admit the certificate of {spec.identity})")
    return None


def _key_id(cert: x509.Certificate, authority: bool = False) -> str:
    """The (authority) key identifier, 8 hex digits: two CAs of one name differ there."""
    try:
        if authority:
            kid = cert.extensions.get_extension_for_class(
                x509.AuthorityKeyIdentifier).value.key_identifier
        else:
            kid = cert.extensions.get_extension_for_class(x509.SubjectKeyIdentifier).value.digest
    except x509.ExtensionNotFound:
        return "?"
    return (kid or b"").hex()[:8] or "?"


def _alert(exc: ssl.SSLError) -> str:
    """The TLS alert of an SSLError, as words: 'unknown ca', 'bad certificate'."""
    reason = (exc.reason or "").lower()
    for prefix in ("tlsv13_alert_", "tlsv1_alert_", "sslv3_alert_"):
        if reason.startswith(prefix):
            return "TLS alert: " + reason[len(prefix):].replace("_", " ")
    return reason.replace("_", " ") or str(exc)
