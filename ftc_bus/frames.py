"""MAVLink 2 frames of one message type packed and parsed with the dialect's own struct layout,
without pymavlink's per-frame bookkeeping: the path of the FCC's commands and status, the
detector's residuals and every frame the codec decodes (the state bundle has its own compiled
path, ftc_bus.state_bundle). `pack` gives the bytes of pymavlink's MAVLink_message.pack for an
unsigned frame; `decode` gives the message object MAVLink.decode gives, or None for a frame it
leaves to pymavlink (signed, malformed, a bad CRC: there the codec's usual rejections apply).
tests/test_codec.py holds both against pymavlink.
"""

from __future__ import annotations

import inspect
import math
import struct
from operator import itemgetter

from fastcrc.crc16 import mcrf4xx        # pymavlink's own CRC-16/MCRF4XX (x25crc)

MAGIC_V2 = 0xFD
_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")


def _payload_packer(message_class):
    """fields → the struct-packed payload, as a function generated for the message's wire order:
    def pack(time_usec, x, …, q, …, quality=0): return layout.pack(time_usec, x, …, *q, …, quality)
    (the arguments are the constructor's, with its defaults for the extension fields)."""
    parameters = [p.replace(annotation=inspect.Parameter.empty)          # names and defaults only
                  for p in inspect.signature(message_class).parameters.values()]
    arrays = dict(zip(message_class.ordered_fieldnames, message_class.array_lengths))
    types = dict(zip(message_class.fieldnames, message_class.fieldtypes))
    wire = ", ".join(f"*{name}" if arrays[name] and types[name] != "char" else name
                     for name in message_class.ordered_fieldnames)
    source = f"def pack(*, {', '.join(map(str, parameters))}):\n    return layout.pack({wire})\n"
    namespace = {"layout": message_class.unpacker}
    exec(source, namespace)          # noqa: S102 — our own dialect's field names only
    return namespace["pack"]


class FrameFormat:
    """One message type's wire layout (fields in wire order, arrays flattened)."""

    def __init__(self, mav_module, message_class, nan_allowed: frozenset = frozenset()):
        self.mav_module = mav_module
        self.cls = message_class
        self.msgid = message_class.id
        self.crc_extra = bytes([message_class.crc_extra])
        self.struct = message_class.unpacker
        self.fieldnames = tuple(message_class.ordered_fieldnames)
        self.array_lengths = tuple(message_class.array_lengths)
        self._payload = _payload_packer(message_class)
        # the constructor's argument order (fieldnames), as slices of the flat wire tuple
        types = dict(zip(message_class.fieldnames, message_class.fieldtypes))
        starts, position = {}, 0
        for name, length in zip(self.fieldnames, self.array_lengths):
            width = 1 if types[name] == "char" else max(length, 1)       # a char array unpacks as one bytes
            starts[name] = (position, width)
            position += width
        self._starts = starts
        self._slices = [starts[name] for name in message_class.fieldnames]
        self._has_strings = "char" in types.values()
        floats = [i for name, (start, width) in starts.items() if name not in nan_allowed
                  and types[name] in ("float", "double") for i in range(start, start + width)]
        self._floats = itemgetter(*floats) if len(floats) > 1 else (lambda t: (t[floats[0]],) if floats else ())

    def pack(self, seq: int, system: int, component: int, fields: dict) -> bytes:
        """The unsigned frame of these field values (arrays as sequences; an extension field left out
        is 0, as in the message's constructor)."""
        payload = self._payload(**fields).rstrip(b"\0") or b"\0"      # MAVLink 2 drops trailing zeros
        body = _HEADER.pack(MAGIC_V2, len(payload), 0, 0, seq, system, component, self.msgid & 0xFFFF,
                            self.msgid >> 16) + payload
        return body + _CRC.pack(mcrf4xx(self.crc_extra, mcrf4xx(body[1:], 0xFFFF)))

    def unpack(self, frame: bytes) -> tuple[tuple, bool] | None:
        """(the flat wire tuple, every float field finite) of an unsigned, well-formed frame with a
        good CRC; None otherwise."""
        length = frame[1]
        if frame[0] != MAGIC_V2 or frame[2] != 0 or len(frame) != 12 + length or length > self.struct.size:
            return None
        if _CRC.unpack_from(frame, 10 + length)[0] != mcrf4xx(self.crc_extra, mcrf4xx(frame[1:10 + length], 0xFFFF)):
            return None
        flat = self.struct.unpack(frame[10:10 + length] + bytes(self.struct.size - length))
        floats = self._floats(flat)
        # a NaN or an infinity makes the sum non-finite; a finite sum is rarely not (huge doubles
        # overflowing), and then each value is asked
        return flat, math.isfinite(sum(floats)) or all(map(math.isfinite, floats))

    def decode(self, frame: bytes) -> tuple[object, bool] | None:
        """(message, every float field finite) of an unsigned, well-formed frame with a good CRC;
        None otherwise."""
        unpacked = self.unpack(frame)
        if unpacked is None:
            return None
        flat, finite = unpacked
        args = [flat[start] if width == 1 else list(flat[start:start + width]) for start, width in self._slices]
        if self._has_strings:
            args = [a.rstrip(b"\0") if isinstance(a, bytes) else a for a in args]
        msg = self.cls(*args)
        msg._signed = False
        msg._msgbuf = bytearray(frame)
        msg._payload = msg._msgbuf[6:-2]
        length = frame[1]
        msg._crc = _CRC.unpack_from(frame, 10 + length)[0]
        msg._header = self.mav_module.MAVLink_header(self.msgid, 0, frame[3], length, frame[4], frame[5], frame[6])
        return msg, finite
