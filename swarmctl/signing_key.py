"""MAVLink 2 signing key files (stdlib only: read by the config, the link and the bridge).

A key file holds the 32-byte secret shared by an agent and its autopilot:
32 raw bytes, or 64 hex digits (surrounding whitespace allowed), e.g. made by
``head -c 32 /dev/urandom > vehicle1.key`` or ``openssl rand -hex 32 > vehicle1.key``.
Keep it readable by its owner only (``chmod 600``).
"""
from __future__ import annotations

import os
from pathlib import Path

KEY_BYTES = 32


class SigningKeyError(ValueError):
    """A key file that cannot be used; the message names the file."""


def parse_key(data: bytes, source: str = "<key>") -> bytes:
    """A 32-byte secret from a key file's content: 32 raw bytes, or 64 hex digits
    (surrounding whitespace allowed). An all-zero key means "signing off" in
    SETUP_SIGNING, so it is refused as a key."""
    raw = bytes(data)
    if len(raw) != KEY_BYTES:
        text = raw.strip()
        try:
            raw = bytes.fromhex(text.decode("ascii")) if len(text) == 2 * KEY_BYTES else b""
        except (UnicodeDecodeError, ValueError):
            raw = b""
        if len(raw) != KEY_BYTES:
            raise SigningKeyError(f"{source}: a signing key is {KEY_BYTES} bytes (raw) or "
                                  f"{2 * KEY_BYTES} hex digits; this file has {len(data)} bytes")
    if not any(raw):
        raise SigningKeyError(f"{source}: an all-zero signing key disables signing; "
                              "write 32 random bytes, e.g. `head -c 32 /dev/urandom > FILE`")
    return raw


def load_key(path: str | os.PathLike) -> bytes:
    """Read and check a key file (see :func:`parse_key`)."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise SigningKeyError(f"{p}: cannot read the signing key: {exc.strerror or exc}") from None
    return parse_key(data, str(p))


def write_new_key(path: str | os.PathLike) -> bytes:
    """Write 32 random bytes as hex to ``path`` (mode 0600); returns the key."""
    key = os.urandom(KEY_BYTES)
    p = Path(path)
    fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(key.hex() + "\n")
    return key
