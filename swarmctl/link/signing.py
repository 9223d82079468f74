"""MAVLink 2 message signing: keys, signing what we send, checking what we hear (pure).

The wire format (MAVLink 2 "Message signing"): a signed frame has bit 0x01 of
its incompat flags set and ends in a 13-byte block: link id (u8), a 48-bit
timestamp (units of 10 us since 2015-01-01 00:00 UTC, little-endian) and the
first 6 bytes of SHA-256(secret key + frame up to and including the timestamp).

The checks are those of the MAVLink C library's ``mavlink_signature_check``,
which PX4 and ArduPilot both run on every received frame once a key is set:

* the signature must match (else ``bad_signature``);
* per stream (link id, sysid, compid) the timestamp must grow (else
  ``replayed``); a stream not seen before is accepted only if its timestamp
  is at most one minute behind our own (else ``old_timestamp``), and at most
  16 streams are remembered (else ``too_many_streams``);
* our own timestamp is then at least the accepted one.

The signature is checked before the stream is touched, so a forged frame with
a timestamp far in the future cannot lock a real stream out (pymavlink's own
parser records the timestamp first; it is not used for checking here).

Unsigned frames are rejected (``unsigned``) unless the link's
``accept_unsigned(msg_id)`` callback allows that message id, as the
autopilots' callbacks do (``sitl_bridge.signing`` has theirs).
"""
from __future__ import annotations

import hashlib
import hmac
import struct
import time
from collections import Counter
from typing import Callable

from swarmctl.signing_key import KEY_BYTES, SigningKeyError, load_key, parse_key  # noqa: F401

EPOCH_2015_UNIX_S = 1420070400
TICKS_PER_S = 100_000                  # 10 us
NEW_STREAM_MAX_AGE_TICKS = 6000 * 1000  # one minute, as mavlink_signature_check
MAX_STREAMS = 16                       # MAVLINK_MAX_SIGNING_STREAMS
IFLAG_SIGNED = 0x01
SIGNATURE_BLOCK_LEN = 13
MSG_SETUP_SIGNING = 256

# Reject reasons (counter keys)
UNSIGNED = "unsigned"
BAD_SIGNATURE = "bad_signature"
REPLAYED = "replayed"
OLD_TIMESTAMP = "old_timestamp"
TOO_MANY_STREAMS = "too_many_streams"


def timestamp_now(unix_s: float | None = None) -> int:
    """The signing timestamp of wall time ``unix_s`` (default: now)."""
    t = time.time() if unix_s is None else unix_s
    return max(0, int((t - EPOCH_2015_UNIX_S) * TICKS_PER_S))


def frame_signature(key: bytes, signed_part: bytes) -> bytes:
    """First 48 bits of SHA-256(key + frame through the timestamp)."""
    return hashlib.sha256(key + signed_part).digest()[:6]


class Signing:
    """Signing state of one link end: our key, link id and timestamp, the
    streams heard, and reject counts by reason (``rejected``).

    ``accept_unsigned(msg_id) -> bool`` may let chosen unsigned messages in
    (``accepted_unsigned`` counts them); ``clock`` is wall time (s, Unix).
    """

    def __init__(self, key: bytes, link_id: int = 0,
                 accept_unsigned: Callable[[int], bool] | None = None,
                 clock: Callable[[], float] = time.time) -> None:
        if len(key) != KEY_BYTES:
            raise ValueError(f"signing key must be {KEY_BYTES} bytes")
        self.key = bytes(key)
        self.link_id = int(link_id) & 0xFF
        self.accept_unsigned = accept_unsigned
        self._clock = clock
        self.timestamp = timestamp_now(clock())
        self.streams: dict[tuple[int, int, int], int] = {}
        self.rejected: Counter = Counter()
        self.accepted_signed = 0
        self.accepted_unsigned = 0
        # While provisioning a peer that has no key yet: its unsigned frames are let in
        # (counted); signed ones are still checked in full.
        self.allow_unsigned = False

    # --- out --------------------------------------------------------------
    def next_timestamp(self) -> int:
        """A timestamp for the next frame: wall time, and always above the last one."""
        t = max(timestamp_now(self._clock()), self.timestamp + 1)
        self.timestamp = t
        return t

    def attach(self, mav) -> None:
        """Make a pymavlink ``MAVLink`` encoder sign what it packs with this key.
        Call :meth:`before_pack` before each pack so its timestamps follow wall time."""
        mav.signing.secret_key = self.key
        mav.signing.link_id = self.link_id
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = self.next_timestamp()
        # where ``mav`` also parses (a channel's pymavlink connection), :meth:`check` decides
        mav.signing.allow_unsigned_callback = lambda _mav, _msg_id: True

    def before_pack(self, mav) -> None:
        t = max(self.next_timestamp(), mav.signing.timestamp)
        self.timestamp = t
        mav.signing.timestamp = t

    def sign(self, unsigned_frame_with_flag: bytes) -> bytes:
        """Append the signature block to a MAVLink 2 frame whose incompat flags
        already have IFLAG_SIGNED set (its CRC covers the flags)."""
        head = unsigned_frame_with_flag + struct.pack("<BQ", self.link_id,
                                                      self.next_timestamp())[:7]
        return head + frame_signature(self.key, head)

    # --- in ---------------------------------------------------------------
    def check(self, msgbuf: bytes, msg_id: int, sysid: int, compid: int) -> str | None:
        """``None`` if the received frame ``msgbuf`` (raw bytes, signature
        included) may be used, else the reject reason (counted)."""
        signed = (len(msgbuf) > SIGNATURE_BLOCK_LEN + 12 and msgbuf[0] == 0xFD
                  and msgbuf[2] & IFLAG_SIGNED)
        if self.accept_unsigned is not None and self.accept_unsigned(msg_id):
            # as mavlink_frame_char_buffer: an allowed message skips the check entirely
            if not signed:
                self.accepted_unsigned += 1
            return None
        if not signed:
            if self.allow_unsigned:
                self.accepted_unsigned += 1
                return None
            return self._reject(UNSIGNED)
        mb = bytes(msgbuf)
        if not hmac.compare_digest(frame_signature(self.key, mb[:-6]), mb[-6:]):
            return self._reject(BAD_SIGNATURE)
        link_id = mb[-13]
        ts = int.from_bytes(mb[-12:-6], "little")
        stream = (link_id, sysid, compid)
        last = self.streams.get(stream)
        if last is None:
            if len(self.streams) >= MAX_STREAMS:
                return self._reject(TOO_MANY_STREAMS)
            if ts + NEW_STREAM_MAX_AGE_TICKS < max(self.timestamp, timestamp_now(self._clock())):
                return self._reject(OLD_TIMESTAMP)
        elif ts <= last:
            return self._reject(REPLAYED)
        self.streams[stream] = ts
        if ts > self.timestamp:
            self.timestamp = ts
        self.accepted_signed += 1
        return None

    def _reject(self, reason: str) -> str:
        self.rejected[reason] += 1
        return reason


def is_signed(msg) -> bool:
    """Whether a decoded pymavlink message arrived signed (flag set; not checked)."""
    buf = msg.get_msgbuf()
    return bool(len(buf) > 2 and buf[0] == 0xFD and buf[2] & IFLAG_SIGNED)
