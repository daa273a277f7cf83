"""MAVLink 2 message signing for commands: keys from a file, signatures and timestamps checked.

Every frame on a command key (ftc/<vid>/cmd/<target>: fault injection, parameters, setpoints) must
be signed with the deployment's secret key when the receiving service has one. The signature is
the MAVLink 2 one (mavlink.io "Message signing"): a 13-byte block after the CRC, link id (1 byte),
timestamp (6 bytes, units of 10 µs since 2015-01-01 00:00 UTC) and the first 6 bytes of
sha256(secret_key + header + payload + CRC + link id + timestamp).

`SignatureCheck` applies the spec's acceptance rules to one frame, in this order, so that a forged
frame cannot move a stream's timestamp: unsigned → "unsigned"; signature mismatch →
"bad_signature"; timestamp not newer than the last accepted one of its stream (link id, system id,
component id) → "replayed"; a new stream whose timestamp is more than a minute behind the local
clock → "stale_timestamp". (A restarted receiver starts with an empty stream table, as in the spec:
within that minute an old frame of a stream it has not seen yet is accepted.)

Key file: the 32-byte secret as 64 hexadecimal characters on the first line (`ftc keygen FILE`
writes one, mode 0600). Senders sign through `Codec(signing_key=...)`, which signs every command
message it encodes (COMMAND_MESSAGES) and nothing else.
"""

from __future__ import annotations

import hashlib
import os
import secrets
import struct
import time
from pathlib import Path

from ftc_bus.errors import ConfigError

EPOCH_2015_UNIX_S = 1420070400
TICKS_PER_S = 100_000                 # the timestamp counts 10 µs
NEW_STREAM_MAX_AGE_TICKS = 60 * TICKS_PER_S
SIGNATURE_LEN = 13
INCOMPAT_SIGNED = 0x01
KEY_ENV = "FTC_SIGNING_KEY_FILE"

# What travels on command keys (and must be signed there).
COMMAND_MESSAGES = frozenset({"COMMAND_LONG", "PARAM_SET", "PARAM_REQUEST_READ", "PARAM_REQUEST_LIST",
                              "SET_ATTITUDE_TARGET"})
REJECTION_KINDS = ("unsigned", "bad_signature", "replayed", "stale_timestamp")


class SigningKeyError(ConfigError):
    pass


def now_ticks(unix_s: float | None = None) -> int:
    """The MAVLink signing timestamp of a wall-clock time (now by default)."""
    return int(((time.time() if unix_s is None else unix_s) - EPOCH_2015_UNIX_S) * TICKS_PER_S)


def load_key(path: str | os.PathLike) -> bytes:
    """The 32-byte secret of a key file; SigningKeyError naming the problem."""
    try:
        text = Path(path).read_text().strip().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise SigningKeyError(f"cannot read signing key {path}: {exc}") from None
    line = text[0].strip() if text else ""
    try:
        key = bytes.fromhex(line)
    except ValueError:
        key = b""
    if len(key) != 32:
        raise SigningKeyError(f"signing key {path}: expected 64 hexadecimal characters (32 bytes) on the "
                              "first line")
    return key


def write_key(path: str | os.PathLike) -> Path:
    """A new random key file (mode 0600); refuses to overwrite one."""
    path = Path(path)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(secrets.token_hex(32) + "\n")
    return path


def resolve_key(path: str | None) -> bytes | None:
    """The key of `path`, or of the file FTC_SIGNING_KEY_FILE names; None when neither is given."""
    path = path or os.environ.get(KEY_ENV)
    return load_key(path) if path else None


def signature(key: bytes, signed_part: bytes) -> bytes:
    """The 6-byte signature of everything in a frame before it (header ... link id, timestamp)."""
    return hashlib.sha256(key + signed_part).digest()[:6]


class SignatureCheck:
    """The receiver's side: one instance per receiving service, keeping each stream's timestamp."""

    def __init__(self, key: bytes, clock=now_ticks):
        self.key = key
        self.clock = clock
        self.stream_ticks: dict[tuple[int, int, int], int] = {}

    def __call__(self, frame: bytes) -> str | None:
        """None when `frame` (one whole MAVLink 2 frame) is acceptable, else the rejection kind."""
        if len(frame) < 10 + SIGNATURE_LEN or not frame[2] & INCOMPAT_SIGNED:
            return "unsigned"
        block = frame[-SIGNATURE_LEN:]
        if signature(self.key, frame[:-6]) != block[7:]:
            return "bad_signature"
        link_id = block[0]
        ticks = struct.unpack("<Q", block[1:7] + b"\0\0")[0]
        stream = (link_id, frame[5], frame[6])
        last = self.stream_ticks.get(stream)
        if last is not None and ticks <= last:
            return "replayed"
        if last is None and ticks + NEW_STREAM_MAX_AGE_TICKS < self.clock():
            return "stale_timestamp"
        self.stream_ticks[stream] = ticks
        return None
