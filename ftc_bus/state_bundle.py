"""The plant/state bundle (messages.py's table: ODOMETRY, HIL_STATE_QUATERNION,
ACTUATOR_OUTPUT_STATUS, AOA_SSA and, with the truth, SIM_STATE) packed and parsed in one compiled call
(numba, cached on disk): the path of every sample of every vehicle, at both ends.

`encode` gives, byte for byte, the frames pymavlink packs for the same messages (unsigned, CRC
with the dialect's CRC_EXTRA, MAVLink 2's trailing zeros dropped); tests/test_codec.py holds it
against pymavlink both ways. `decode` reads a bundle exactly as the plant sends it (those frames
in that order, unsigned, well formed, good CRCs, accepted system ids, finite floats, one time_usec)
and returns None for anything else: the codec's decode() then judges it, with its counted
rejections (messages.decode_state_payload).

Each message's wire layout (fields in wire order, arrays flattened) comes from the dialect's own
struct format; a field's position in that flat order is `_Layout.where`. The sums below are the
Python expressions of messages.py written once more in compiled form; the products and libm calls
are the same, so both give the same numbers to the bit.
"""

from __future__ import annotations

import math
import re
import sys
from operator import attrgetter

import numpy as np
from numba import njit

from ftc_bus import messages as m

if sys.byteorder != "little":       # the kernels write the wire's little-endian bytes as the machine's
    raise ImportError("ftc_bus.state_bundle needs a little-endian machine")

_CODES = "BbHhIiQqfd"               # the struct format characters, by kernel type code
_SIZES = np.array([1, 1, 2, 2, 4, 4, 8, 8, 4, 8], dtype=np.int64)
_RANGES = np.array([[0, 255], [-128, 127], [0, 65535], [-32768, 32767], [0, 2 ** 32 - 1],
                    [-2 ** 31, 2 ** 31 - 1], [0, 2 ** 63 - 1], [-2 ** 63, 2 ** 63 - 1], [0, 0], [0, 0]],
                   dtype=np.float64)
_F32, _F64 = 8, 9
FLT_MAX = 3.4028234663852886e38
# the bundle's messages, in the order the plant sends them
ODOMETRY, HIL, SERVO, AIR, SIM = range(5)
N_MESSAGES = 5
_LAT_SCALE = m._M_PER_DEG_LAT
_LON_SCALE = m._M_PER_DEG_LAT * math.cos(math.radians(m.ORIGIN_LAT_DEG))
_CODE, _OFFSET, _NAN_ALLOWED = range(3)        # _Layout.table's rows
_COUNT, _SIZE, _ID, _CRC_EXTRA = range(4)        # _Layout.meta's columns
# encode's error codes
OK, NOT_INTEGRAL, OUT_OF_RANGE, FLOAT_OVERFLOW = range(4)
ERRORS = {NOT_INTEGRAL: "a non-finite value for an integer field",
          OUT_OF_RANGE: "a value outside its integer field's range",
          FLOAT_OVERFLOW: "a value too large for a float32 field"}


class _Layout:
    """The bundle's messages' flat wire layouts as arrays for the kernels (row = message)."""

    def __init__(self, mav_module):
        classes = (mav_module.MAVLink_odometry_message, mav_module.MAVLink_hil_state_quaternion_message,
                   mav_module.MAVLink_actuator_output_status_message, mav_module.MAVLink_aoa_ssa_message,
                   mav_module.MAVLink_sim_state_message)
        flat = [self._flat(c) for c in classes]
        width = max(len(f) for f in flat)
        # per message, per flat element: [type code, byte offset in the payload, NaN allowed]
        self.table = np.zeros((N_MESSAGES, 3, width), dtype=np.int64)
        self.template = np.zeros((N_MESSAGES, width))            # what every bundle carries: the constants
        for i, elements in enumerate(flat):
            position = 0
            for j, code in enumerate(elements):
                self.table[i, _CODE, j], self.table[i, _OFFSET, j] = code, position
                position += _SIZES[code]
        # per message: [flat elements, payload size, message id, CRC_EXTRA]
        self.meta = np.array([[len(f), c.unpacker.size, c.id, c.crc_extra] for f, c in zip(flat, classes)],
                             dtype=np.int64)
        starts = [self._starts(c) for c in classes]
        odometry = starts[ODOMETRY]
        for name in ("pose_covariance", "velocity_covariance"):   # "unknown covariance": NaN, then zeros
            start, length = odometry[name]
            self.template[ODOMETRY, start] = math.nan
            self.table[ODOMETRY, _NAN_ALLOWED, start:start + length] = 1
        for name, value in (("frame_id", mav_module.MAV_FRAME_LOCAL_NED),
                            ("child_frame_id", mav_module.MAV_FRAME_BODY_FRD),
                            ("estimator_type", mav_module.MAV_ESTIMATOR_TYPE_NAIVE), ("quality", 100)):
            self.template[ODOMETRY, odometry[name][0]] = value
        # where each field the kernels write or read sits in its message's flat tuple
        self.where = np.array([starts[i][name][0] for i, name in _FIELDS], dtype=np.int64)
        self.bundle_bytes = N_MESSAGES * (12 + int(self.meta[:, _SIZE].max()))     # the most a bundle takes

    @staticmethod
    def _flat(message_class) -> list[int]:
        codes = []
        for count, char in re.findall(r"(\d*)([a-zA-Z])", message_class.unpacker.format.lstrip("<")):
            codes += [_CODES.index(char)] * int(count or 1)
        return codes

    @staticmethod
    def _starts(message_class) -> dict[str, tuple[int, int]]:
        starts, position = {}, 0
        for name, length in zip(message_class.ordered_fieldnames, message_class.array_lengths):
            starts[name] = (position, max(length, 1))
            position += max(length, 1)
        return starts


# (message, field) of every `where` entry, in the order the kernels index them
_FIELDS = ((ODOMETRY, "time_usec"), (ODOMETRY, "x"), (ODOMETRY, "y"), (ODOMETRY, "z"), (ODOMETRY, "q"),
           (ODOMETRY, "vx"), (ODOMETRY, "vy"), (ODOMETRY, "vz"), (ODOMETRY, "rollspeed"), (ODOMETRY, "pitchspeed"),
           (ODOMETRY, "yawspeed"),
           (HIL, "time_usec"), (HIL, "attitude_quaternion"), (HIL, "rollspeed"), (HIL, "pitchspeed"), (HIL, "yawspeed"),
           (HIL, "lat"), (HIL, "lon"), (HIL, "alt"), (HIL, "vx"), (HIL, "vy"), (HIL, "vz"), (HIL, "ind_airspeed"),
           (HIL, "true_airspeed"),
           (SERVO, "time_usec"), (SERVO, "active"), (SERVO, "actuator"),
           (AIR, "time_usec"), (AIR, "AOA"), (AIR, "SSA"),
           (SIM, "q1"), (SIM, "roll"), (SIM, "xgyro"), (SIM, "lat"), (SIM, "lon"), (SIM, "alt"), (SIM, "vn"))
(_O_TIME, _O_X, _O_Y, _O_Z, _O_Q, _O_VX, _O_VY, _O_VZ, _O_P, _O_Q_RATE, _O_R,
 _H_TIME, _H_Q, _H_P, _H_Q_RATE, _H_R, _H_LAT, _H_LON, _H_ALT, _H_VX, _H_VY, _H_VZ, _H_IAS, _H_TAS,
 _S_TIME, _S_ACTIVE, _S_ACTUATOR,
 _A_TIME, _A_AOA, _A_SSA,
 _T_Q, _T_ATTITUDE, _T_GYRO, _T_LAT, _T_LON, _T_ALT, _T_VN) = range(len(_FIELDS))
_GROUPED_ACTIVE, _SERVOS_ACTIVE, _SERVO_SLOT = m._GROUPED_ACTIVE, m._SERVOS_ACTIVE, m._SERVO_SLOT
N_SERVOS, N_TRUTH = len(m.MONITORED_SERVOS), len(m.TRUTH_FIELDS)
# PlantState's float fields after time_usec, in declaration order (the kernels' `values`)
SCALARS = tuple(m.PlantState.__dataclass_fields__)[1:-2]
_scalars = attrgetter(*SCALARS)
# messages.py's constants, frozen into the kernels when they compile (numba's cache is keyed on this
# file alone: a change to them there needs the cache cleared, python -m ftc_bus recompiles)
_FT_TO_M, _ORIGIN_LAT_DEG, _ORIGIN_LON_DEG = m.FT_TO_M, m.ORIGIN_LAT_DEG, m.ORIGIN_LON_DEG
_RAD_TO_DEG, _DEG_TO_RAD = 180.0 / math.pi, math.pi / 180.0   # math.degrees' and math.radians' factors

_LAYOUTS: dict = {}


def layout(codec) -> _Layout:
    key = id(codec.mav_module)
    return _LAYOUTS.get(key) or _LAYOUTS.setdefault(key, _Layout(codec.mav_module))


# --- the kernels ----------------------------------------------------------------------------------

@njit(cache=True)
def _crc(buf, start, stop, crc):
    """CRC-16/MCRF4XX (MAVLink's x25) of buf[start:stop], continued from crc."""
    for i in range(start, stop):
        tmp = buf[i] ^ (crc & 0xFF)
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


@njit(cache=True)
def _crc_frame(buf, start, stop, crc_extra):
    """A MAVLink 2 frame's CRC: over buf[start:stop] (header after the magic byte, payload), then
    the message's CRC_EXTRA byte."""
    crc = _crc(buf, start, stop, 0xFFFF)
    tmp = crc_extra ^ (crc & 0xFF)
    tmp = (tmp ^ (tmp << 4)) & 0xFF
    return ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF


@njit(cache=True)
def euler_to_quaternion(phi, theta, psi):
    """ZYX Euler angles [rad] -> unit quaternion (w, x, y, z) (messages.euler_to_quaternion)."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


@njit(cache=True)
def quaternion_to_euler(w, x, y, z):
    """Quaternion (w, x, y, z) of non-zero length -> ZYX Euler angles (phi, theta, psi) [rad],
    normalised first (messages.quaternion_to_euler)."""
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return phi, theta, psi


@njit(cache=True)
def body_to_ned(phi, theta, psi, x, y, z):
    """A body-axis vector in north-east-down, ZYX Euler angles [rad] (messages.body_to_ned)."""
    cph, sph, cth, sth = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    cps, sps = math.cos(psi), math.sin(psi)
    return ((cth * cps) * x + (sph * sth * cps - cph * sps) * y + (cph * sth * cps + sph * sps) * z,
            (cth * sps) * x + (sph * sth * sps + cph * cps) * y + (cph * sth * sps - sph * cps) * z,
            -sth * x + (sph * cth) * y + (cph * cth) * z)


@njit(cache=True)
def lat_lon_deg(north_ft, east_ft):
    """Latitude and longitude [deg] of a north/east offset from the origin (messages.lat_lon_deg)."""
    return _ORIGIN_LAT_DEG + north_ft * _FT_TO_M / _LAT_SCALE, _ORIGIN_LON_DEG + east_ft * _FT_TO_M / _LON_SCALE


@njit(cache=True)
def _frame(values, table, meta, seq, system, component, time_usec, time_offset, out, at):
    """One frame of a message's flat values written into out[at:]: header, payload (trailing zeros
    dropped, at least one byte), CRC. time_usec (exact, int) goes to the payload byte time_offset
    (−1: none). Returns (the end of the frame, an error code)."""
    codes, offsets = table[_CODE], table[_OFFSET]
    count, size, msgid = meta[_COUNT], meta[_SIZE], meta[_ID]
    payload = at + 10
    out[payload:payload + size] = 0
    bits32 = np.empty(1, np.float32)
    bits64 = np.empty(1, np.float64)
    for j in range(count):
        code, v, p = codes[j], values[j], payload + offsets[j]
        if code == _F32:
            bits32[0] = v
            if math.isinf(bits32[0]) and not math.isinf(v):
                return at, FLOAT_OVERFLOW
            out[p:p + 4] = bits32.view(np.uint8)
        elif code == _F64:
            bits64[0] = v
            out[p:p + 8] = bits64.view(np.uint8)
        else:
            if not math.isfinite(v) or v != math.floor(v):
                return at, NOT_INTEGRAL
            if v < _RANGES[code, 0] or v > _RANGES[code, 1]:
                return at, OUT_OF_RANGE
            iv = np.int64(v)
            for b in range(_SIZES[code]):
                out[p + b] = (iv >> (8 * b)) & 0xFF
    if time_offset >= 0:
        for b in range(8):
            out[payload + time_offset + b] = (time_usec >> (8 * b)) & 0xFF
    length = size
    while length > 1 and out[payload + length - 1] == 0:
        length -= 1
    out[at] = 0xFD
    out[at + 1] = length
    out[at + 2] = 0
    out[at + 3] = 0
    out[at + 4] = seq
    out[at + 5] = system
    out[at + 6] = component
    out[at + 7] = msgid & 0xFF
    out[at + 8] = (msgid >> 8) & 0xFF
    out[at + 9] = (msgid >> 16) & 0xFF
    end = payload + length
    crc = _crc_frame(out, at + 1, end, meta[_CRC_EXTRA])
    out[end] = crc & 0xFF
    out[end + 1] = crc >> 8
    return end + 2, OK


@njit(cache=True)
def encode_bundle(time_usec, s, servos_sent, truth_sent, seq, system, component, template, table, meta, where, out):
    """messages.encode_state's frames into out: s = [the PlantState's SCALARS, its servos
    (N_SERVOS) when servos_sent, its truth (N_TRUTH) when truth_sent]. Returns (bytes written,
    error code)."""
    u, v, w, p, q, r, phi, theta, psi = s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8]
    north, east, down, airspeed, altitude, alpha, beta = s[9], s[10], s[11], s[12], s[13], s[14], s[15]
    ft = _FT_TO_M
    values = template.copy()
    quaternion = euler_to_quaternion(phi, theta, psi)
    o = values[ODOMETRY]
    o[where[_O_X]], o[where[_O_Y]], o[where[_O_Z]] = north * ft, east * ft, down * ft
    for i in range(4):
        o[where[_O_Q] + i] = quaternion[i]
    o[where[_O_VX]], o[where[_O_VY]], o[where[_O_VZ]] = u * ft, v * ft, w * ft
    o[where[_O_P]], o[where[_O_Q_RATE]], o[where[_O_R]] = p, q, r
    v_ned = body_to_ned(phi, theta, psi, u, v, w)
    lat, lon = lat_lon_deg(north, east)
    h = values[HIL]
    for i in range(4):
        h[where[_H_Q] + i] = quaternion[i]
    h[where[_H_P]], h[where[_H_Q_RATE]], h[where[_H_R]] = p, q, r
    if not (math.isfinite(lat) and math.isfinite(lon) and math.isfinite(altitude)):
        return 0, NOT_INTEGRAL
    # round(): half to even, as np.rint (the integer field's range is _frame's check)
    h[where[_H_LAT]] = np.rint(lat * 1e7)
    h[where[_H_LON]] = np.rint(lon * 1e7)
    h[where[_H_ALT]] = np.rint(altitude * ft * 1000.0)
    for i in range(3):                       # int(min(max(·))): clamped, then truncated towards 0
        speed = v_ned[i] * ft * 100.0
        if math.isnan(speed):
            return 0, NOT_INTEGRAL
        h[where[_H_VX] + i] = math.trunc(min(max(speed, -32767.0), 32767.0))
    if math.isnan(airspeed):
        return 0, NOT_INTEGRAL
    airspeed_cms = math.trunc(min(max(airspeed * ft * 100.0, 0.0), 65535.0))
    h[where[_H_IAS]], h[where[_H_TAS]] = airspeed_cms, airspeed_cms
    a = values[SERVO]
    a[where[_S_ACTIVE]] = _GROUPED_ACTIVE | (_SERVOS_ACTIVE if servos_sent else 0)
    for i in range(4 + (N_SERVOS if servos_sent else 0)):     # the grouped surfaces, then each servo
        a[where[_S_ACTUATOR] + i] = s[16 + i]
    air = values[AIR]
    air[where[_A_AOA]], air[where[_A_SSA]] = alpha * _RAD_TO_DEG, beta * _RAD_TO_DEG
    truth = s[20 + (N_SERVOS if servos_sent else 0):]
    at = 0
    for k in range(N_MESSAGES if truth_sent else SIM):
        if k == SIM:
            t = values[SIM]
            true_quaternion = euler_to_quaternion(truth[0], truth[1], truth[2])
            for i in range(4):
                t[where[_T_Q] + i] = true_quaternion[i]
            for i in range(3):
                t[where[_T_ATTITUDE] + i] = truth[i]
                t[where[_T_GYRO] + i] = truth[3 + i]
                t[where[_T_VN] + i] = v_ned[i] * ft
            t[where[_T_LAT]], t[where[_T_LON]], t[where[_T_ALT]] = lat, lon, altitude * ft
        time_offset = -1 if k == SIM else table[k, _OFFSET, where[(_O_TIME, _H_TIME, _S_TIME, _A_TIME)[k]]]
        at, error = _frame(values[k], table[k], meta[k], seq, system, component, time_usec, time_offset, out, at)
        if error != OK:
            return 0, error
    return at, OK


@njit(cache=True)
def _unpack(raw, table, count, values):
    """A payload zero-extended to its message's size (raw) into its flat values; False when a
    float field that must be finite is not."""
    word = np.empty(8, dtype=np.uint8)
    as_f32, as_f64 = word[:4].view(np.float32), word.view(np.float64)
    for j in range(count):
        code, p = table[_CODE, j], table[_OFFSET, j]
        if code == _F32:
            word[:4] = raw[p:p + 4]
            v = np.float64(as_f32[0])
        elif code == _F64:
            word[:] = raw[p:p + 8]
            v = as_f64[0]
        else:
            v = np.float64(_integer(raw, p, code))
        if code >= _F32 and not table[_NAN_ALLOWED, j] and not math.isfinite(v):
            return False
        values[j] = v
    return True


@njit(cache=True)
def _integer(raw, p, code):
    """The little-endian integer of type `code` at raw[p:], sign-extended for the signed types."""
    iv = np.int64(0)
    for b in range(_SIZES[code]):
        iv |= np.int64(raw[p + b]) << (8 * b)
    if code in (1, 3, 5):                    # int8, int16, int32
        bits = 8 * _SIZES[code]
        if iv >= (np.int64(1) << (bits - 1)):
            iv -= np.int64(1) << bits
    return iv


@njit(cache=True)
def decode_bundle(buf, accepted, table, meta, where, out):
    """The PlantState of a bundle as the plant sends it into out = [SCALARS…, servos (N_SERVOS),
    truth (N_TRUTH)]; returns (frames read, time_usec, servos sent, truth sent), frames read 0 for
    a bundle this path does not take. accepted[system id]: the codec accepts that system."""
    values = np.zeros((N_MESSAGES, table.shape[2]))
    at, frames, n = 0, 0, buf.size
    times = np.zeros(SIM, dtype=np.int64)
    while at < n:
        k = frames
        if k > SIM or n - at < 12 or buf[at] != 0xFD or buf[at + 2] != 0 or buf[at + 3] != 0:
            return 0, 0, False, False
        length = np.int64(buf[at + 1])
        msgid = np.int64(buf[at + 7]) | (np.int64(buf[at + 8]) << 8) | (np.int64(buf[at + 9]) << 16)
        end = at + 10 + length
        if msgid != meta[k, _ID] or length > meta[k, _SIZE] or end + 2 > n or not accepted[buf[at + 5]]:
            return 0, 0, False, False
        crc = _crc_frame(buf, at + 1, end, meta[k, _CRC_EXTRA])
        if (crc & 0xFF) != buf[end] or (crc >> 8) != buf[end + 1]:
            return 0, 0, False, False
        raw = np.zeros(meta[k, _SIZE], dtype=np.uint8)     # MAVLink 2 dropped the trailing zeros
        raw[:length] = buf[at + 10:end]
        if not _unpack(raw, table[k], meta[k, _COUNT], values[k]):
            return 0, 0, False, False
        if k < SIM:                                          # uint64, exact (not through a float)
            times[k] = _integer(raw, table[k, _OFFSET, where[(_O_TIME, _H_TIME, _S_TIME, _A_TIME)[k]]], 7)
            if times[k] < 0:                                 # beyond 2**63: decode() takes it
                return 0, 0, False, False
        frames += 1
        at = end + 2
    if frames < SIM or times[0] != times[1] or times[1] != times[2] or times[2] != times[3]:
        return 0, 0, False, False
    o, h, a, air, t = values[ODOMETRY], values[HIL], values[SERVO], values[AIR], values[SIM]
    qw, qx, qy, qz = o[where[_O_Q]], o[where[_O_Q] + 1], o[where[_O_Q] + 2], o[where[_O_Q] + 3]
    if not math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz) > 0.0:      # decode() says why
        return 0, 0, False, False
    phi, theta, psi = quaternion_to_euler(qw, qx, qy, qz)
    to_ft = 1.0 / _FT_TO_M
    scalars = (o[where[_O_VX]] * to_ft, o[where[_O_VY]] * to_ft, o[where[_O_VZ]] * to_ft,
               o[where[_O_P]], o[where[_O_Q_RATE]], o[where[_O_R]], phi, theta, psi,
               o[where[_O_X]] * to_ft, o[where[_O_Y]] * to_ft, o[where[_O_Z]] * to_ft,
               h[where[_H_TAS]] / 100.0 * to_ft, h[where[_H_ALT]] / 1000.0 * to_ft,
               air[where[_A_AOA]] * _DEG_TO_RAD, air[where[_A_SSA]] * _DEG_TO_RAD)
    for i in range(16):
        out[i] = scalars[i]
    for i in range(4 + N_SERVOS):
        out[16 + i] = a[where[_S_ACTUATOR] + i]
    for i in range(3):
        out[16 + 4 + N_SERVOS + i] = t[where[_T_ATTITUDE] + i]
        out[16 + 4 + N_SERVOS + 3 + i] = t[where[_T_GYRO] + i]
    active = np.int64(a[where[_S_ACTIVE]])
    return frames, times[0], (active & _SERVOS_ACTIVE) == _SERVOS_ACTIVE, frames == N_MESSAGES


# --- the codec's side -----------------------------------------------------------------------------

def encode(codec, state: m.PlantState) -> bytes:
    """messages.encode_state: the bundle's frames with the codec's ids and sequence number.
    ValueError for a state the wire cannot carry (a non-finite or out-of-range value for an
    integer field, a float beyond float32, servos or truth of the wrong length)."""
    if state.servo_deg and len(state.servo_deg) != N_SERVOS:
        raise ValueError(f"servo_deg needs {N_SERVOS} positions {m.MONITORED_SERVOS}, got {len(state.servo_deg)}")
    if state.truth and len(state.truth) != N_TRUTH:
        raise ValueError(f"truth needs {m.TRUTH_FIELDS}, got {len(state.truth)} values")
    if not 0 <= state.time_usec < 2 ** 63:
        raise ValueError(f"time_usec {state.time_usec} does not fit the wire's uint64 field")
    lay = layout(codec)
    out = np.empty(lay.bundle_bytes, dtype=np.uint8)      # per call: Zenoh calls back on several threads
    values = np.array(_scalars(state) + state.servo_deg + state.truth, dtype=float)
    n, error = encode_bundle(int(state.time_usec), values, bool(state.servo_deg), bool(state.truth), codec.sequence,
                             codec.system_id, codec.component_id, lay.template, lay.table, lay.meta, lay.where, out)
    if error != OK:
        raise ValueError(f"the state at time_usec {state.time_usec} has {ERRORS[error]}: the wire cannot carry it")
    return out[:n].tobytes()


def decode(codec, payload: bytes) -> m.PlantState | None:
    """The PlantState of a bundle exactly as the plant sends it, its frames counted as accepted;
    None, with nothing counted, for any other payload."""
    lay = layout(codec)
    out = np.empty(len(SCALARS) + N_SERVOS + N_TRUTH)
    frames, time_usec, servos_sent, truth_sent = decode_bundle(
        np.frombuffer(payload, dtype=np.uint8), codec.accepted_systems, lay.table, lay.meta, lay.where, out)
    if not frames:
        return None
    codec.frames_accepted += frames
    values = out.tolist()
    n = len(SCALARS)
    return _plant_state(int(time_usec), values[:n], tuple(values[n:n + N_SERVOS]) if servos_sent else (),
                        tuple(values[n + N_SERVOS:]) if truth_sent else ())


def warm_up() -> None:
    """Load the kernels from numba's cache (or compile them): a bundle with and without servos and
    truth encoded and decoded, and the conversions messages.py takes from here. A service calls it
    before it says it is up, so that the first sample does not pay the load (python -m ftc_bus)."""
    from ftc_bus.codec import Codec

    codec = Codec(1, m.COMP_PLANT)
    for servos, truth in (((), ()), ((0.0,) * N_SERVOS, (0.0,) * N_TRUTH)):
        state = m.PlantState(0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, servo_deg=servos, truth=truth)
        m.decode_state_payload(codec, m.encode_state(codec, state))
    m.body_to_ned(0.0, 0.0, 0.0, (1.0, 0.0, 0.0))
    m.lat_lon_deg(0.0, 0.0)
    m.quaternion_to_euler(m.euler_to_quaternion(0.0, 0.0, 0.0))


_STATE_FIELDS = tuple(m.PlantState.__dataclass_fields__)


def _plant_state(time_usec: int, scalars: list, servo_deg: tuple, truth: tuple) -> m.PlantState:
    """PlantState(time_usec, *scalars, servo_deg, truth), filled in directly: the frozen dataclass's
    __init__ sets each of its 23 fields through object.__setattr__ (4 µs a sample); the object is
    the same (fields, equality, hash, repr)."""
    state = object.__new__(m.PlantState)
    state.__dict__.update(zip(_STATE_FIELDS, (time_usec, *scalars, servo_deg, truth)))
    return state
