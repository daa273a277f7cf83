"""MAVLink 2 framing: encode messages, split and decode Zenoh payloads, reject bad input.

A Zenoh payload carries one or more complete MAVLink 2 frames. `Codec.decode` never raises: every
frame that is truncated, has a bad magic byte or CRC, an unknown message id, the wrong system id,
or a non-finite float field is dropped, counted per kind in `rejections`, and logged the first
time that kind is seen (so a hostile flood cannot flood the log).
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Iterable

import numpy as np

from ftc_bus import dialect, signing
from ftc_bus.frames import FrameFormat

log = logging.getLogger(__name__)

MAVLINK2_MAGIC = 0xFD
HEADER_LEN = 10
CRC_LEN = 2

# Float fields where the MAVLink spec itself gives NaN a meaning ("unknown").
NAN_ALLOWED_FIELDS = {
    "ODOMETRY": {"pose_covariance", "velocity_covariance"},
}


class Codec:
    """One MAVLink endpoint: our own (system, component) ids for encoding, and the system ids we
    accept when decoding (None accepts any, e.g. for a ground station listening to ftc/**)."""

    def __init__(self, system_id: int, component_id: int,
                 accept_system_ids: Iterable[int] | None = None, name: str = "codec",
                 signing_key: bytes | None = None, link_id: int = 0):
        """signing_key: command messages (signing.COMMAND_MESSAGES) are signed with it, on MAVLink
        link `link_id`; everything else goes out unsigned."""
        self.mav_module = dialect.load()
        self._mav = self.mav_module.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._mav.robust_parsing = True
        self._signed_mav = None
        if signing_key is not None:
            self._signed_mav = self.mav_module.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
            sig = self._signed_mav.signing
            sig.secret_key, sig.link_id, sig.sign_outgoing = signing_key, link_id, True
        self.accept_system_ids = None if accept_system_ids is None else frozenset(accept_system_ids)
        # the same as a lookup table by system id, for the compiled state bundle (state_bundle.decode)
        accepted = self.accept_system_ids
        self.accepted_systems = np.array([accepted is None or i in accepted for i in range(256)])
        self.name = name
        self.rejections: Counter[str] = Counter()
        self.frames_accepted = 0
        self._formats: dict[int, FrameFormat] = {}

    def wire_format(self, message_class) -> FrameFormat:
        """`message_class`'s wire layout (built once per codec)."""
        fmt = self._formats.get(message_class.id)
        if fmt is None:
            fmt = FrameFormat(self.mav_module, message_class,
                              frozenset(NAN_ALLOWED_FIELDS.get(message_class.msgname, ())))
            self._formats[message_class.id] = fmt
        return fmt

    # -- encoding -----------------------------------------------------------------------------
    def encode(self, *messages) -> bytes:
        """Pack messages (pymavlink message objects) into one payload of concatenated frames."""
        return b"".join(bytes(m.pack(self._mav_for(m))) for m in messages)

    def frame(self, message_class, **fields) -> bytes:
        """One unsigned frame of `message_class` (a dialect class) with these fields, straight from
        their values: the bytes encode() gives for the same message, without building it."""
        if self._signed_mav is not None and message_class.msgname in signing.COMMAND_MESSAGES:
            raise ValueError(f"{message_class.msgname} is signed on this link: use encode()")
        return self.wire_format(message_class).pack(self._mav.seq, self._mav.srcSystem, self._mav.srcComponent, fields)

    def _mav_for(self, msg):
        if self._signed_mav is None or msg.get_type() not in signing.COMMAND_MESSAGES:
            return self._mav
        sig = self._signed_mav.signing     # timestamps from the wall clock, strictly increasing
        sig.timestamp = max(sig.timestamp, signing.now_ticks())
        return self._signed_mav

    @property
    def system_id(self) -> int:
        return self._mav.srcSystem

    @property
    def component_id(self) -> int:
        return self._mav.srcComponent

    @property
    def sequence(self) -> int:
        """The sequence number the next frame packed with frame() carries."""
        return self._mav.seq

    @property
    def messages(self):
        """The dialect's message constructors, e.g. `codec.messages.MAVLink_heartbeat_message`."""
        return self.mav_module

    # -- decoding -----------------------------------------------------------------------------
    def reject(self, kind: str, detail: str = "") -> None:
        """Count a rejection of `kind`; log only the first one of each kind."""
        self.rejections[kind] += 1
        if self.rejections[kind] == 1:
            log.warning("%s: rejected input (%s)%s; further rejections of this kind are only counted",
                        self.name, kind, f": {detail}" if detail else "")

    def decode(self, payload: bytes, verify=None) -> list:
        """All valid messages in `payload`, in order. Never raises. verify(frame) -> None or a
        rejection kind (signing.SignatureCheck) is asked first about every frame; a frame it
        rejects is counted as "command_<kind>"."""
        out: list = []
        try:
            data = bytes(payload)
        except Exception as exc:  # a payload object that cannot even become bytes
            self.reject("unreadable_payload", repr(exc))
            return out
        pos = 0
        while pos < len(data):
            if data[pos] != MAVLINK2_MAGIC:
                self.reject("bad_magic", f"byte 0x{data[pos]:02x} at offset {pos}")
                return out  # cannot resynchronise reliably inside one payload
            if len(data) - pos < HEADER_LEN:
                self.reject("truncated", f"{len(data) - pos} bytes left, header needs {HEADER_LEN}")
                return out
            payload_len = data[pos + 1]
            signed = data[pos + 2] & signing.INCOMPAT_SIGNED
            frame_len = HEADER_LEN + payload_len + CRC_LEN + (signing.SIGNATURE_LEN if signed else 0)
            if len(data) - pos < frame_len:
                self.reject("truncated", f"frame needs {frame_len} bytes, {len(data) - pos} left")
                return out
            frame = data[pos:pos + frame_len]
            pos += frame_len
            refused = verify(frame) if verify is not None else None
            if refused:
                self.reject(f"command_{refused}", f"frame of message id {frame[7] | frame[8] << 8 | frame[9] << 16}")
                continue
            msg = self._decode_frame(frame)
            if msg is not None:
                self.frames_accepted += 1
                out.append(msg)
        return out

    def _decode_frame(self, frame: bytes):
        msgid = frame[7] | (frame[8] << 8) | (frame[9] << 16)
        if msgid not in self.mav_module.mavlink_map:
            self.reject("unknown_id", f"message id {msgid}")
            return None
        fast = self.wire_format(self.mav_module.mavlink_map[msgid]).decode(frame)
        if fast is None:                # signed or malformed: pymavlink decides (and says why)
            try:
                msg = self._mav.decode(bytearray(frame))
            except Exception as exc:  # pymavlink raises MAVError and struct errors
                text = str(exc).lower()
                self.reject("bad_crc" if "crc" in text else "undecodable", str(exc))
                return None
            finite = False
        else:
            msg, finite = fast
        if self.accept_system_ids is not None and msg.get_srcSystem() not in self.accept_system_ids:
            self.reject("wrong_system_id", f"system {msg.get_srcSystem()} on {msg.get_type()}")
            return None
        bad_field = None if finite else _first_non_finite_field(msg)
        if bad_field is not None:
            self.reject("non_finite", f"{msg.get_type()}.{bad_field}")
            return None
        return msg


def _first_non_finite_field(msg) -> str | None:
    allowed = NAN_ALLOWED_FIELDS.get(msg.get_type(), ())
    for name in msg.get_fieldnames():
        if name in allowed:
            continue
        value = getattr(msg, name)
        if isinstance(value, float):
            if not math.isfinite(value):
                return name
        elif isinstance(value, list) and value and isinstance(value[0], float):
            if not all(map(math.isfinite, value)):
                return name
    return None
