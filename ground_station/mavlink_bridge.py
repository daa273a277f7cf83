"""MAVLink bridge: the stack as one vehicle to standard ground-control software over UDP.

Out (to the GCS, default udp 127.0.0.1:14550, the port QGroundControl and MAVProxy listen on):
HEARTBEAT once a second (fixed wing), and from each state sample, at most `telemetry_hz`:
ATTITUDE, GLOBAL_POSITION_INT and VFR_HUD; every alert as STATUSTEXT with its MAV_SEVERITY; the
FCC's PARAM_VALUE answers and the services' COMMAND_ACKs. Everything is sent as the vehicle
(system id = vehicle id, component MAV_COMP_ID_AUTOPILOT1), re-encoded, never the bus's frames.

In (from the GCS, on the same socket): the parameter protocol (PARAM_REQUEST_LIST,
PARAM_REQUEST_READ, PARAM_SET) and SET_ATTITUDE_TARGET go to the FCC, COMMAND_LONG to the plant
(fault injection, FTC_CMD_*), each re-encoded by the ground station's bus codec: the services
validate them as every command (unknown command: MAV_RESULT_UNSUPPORTED; refused parameter: the
value in effect comes back). Messages addressed to another system, messages a GCS sends that ask
nothing of the vehicle (its HEARTBEAT) and any other type are counted, not forwarded; malformed
datagrams are counted by the bridge's codec (never raised).

`GcsTranslator` is the pure part (messages in, messages out); `MavlinkBridge` owns the socket.
"""

from __future__ import annotations

import logging
import math
import socket
import threading
import time
from collections import Counter

from ftc_bus import keys
from ftc_bus.codec import Codec
from ftc_bus.messages import FT_TO_M, PlantState, lat_lon_deg

log = logging.getLogger("ground_station.bridge")

DEFAULT_GCS = ("127.0.0.1", 14550)
AUTOPILOT_COMPONENT = 1          # MAV_COMP_ID_AUTOPILOT1
TO_FCC = ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET", "SET_ATTITUDE_TARGET")
TO_PLANT = ("COMMAND_LONG",)
GCS_OWN = ("HEARTBEAT", "SYSTEM_TIME", "TIMESYNC", "REQUEST_DATA_STREAM")   # ask nothing the stack can do


class GcsTranslator:
    def __init__(self, vehicle_id: int, telemetry_hz: float = 10.0):
        if not telemetry_hz > 0:
            raise ValueError(f"bridge telemetry rate must be > 0 Hz, got {telemetry_hz}")
        self.vid = vehicle_id
        self.codec = Codec(vehicle_id, AUTOPILOT_COMPONENT, name="bridge")   # decodes the GCS, encodes as the vehicle
        self.m = self.codec.messages
        self.min_interval_usec = int(1e6 / telemetry_hz)
        self._next_usec = 0
        self.ignored: Counter[str] = Counter()

    def heartbeat(self):
        m = self.m
        return m.MAVLink_heartbeat_message(m.MAV_TYPE_FIXED_WING, m.MAV_AUTOPILOT_GENERIC,
                                           m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, m.MAV_STATE_ACTIVE, 3)

    def telemetry(self, s: PlantState) -> list:
        """ATTITUDE, GLOBAL_POSITION_INT, VFR_HUD of one sample, or [] between telemetry ticks."""
        if s.time_usec < self._next_usec:
            return []
        self._next_usec = s.time_usec + self.min_interval_usec
        m = self.m
        boot_ms = int(s.time_usec // 1000) & 0xFFFFFFFF
        lat, lon = lat_lon_deg(s.north_ft, s.east_ft)
        heading_deg = math.degrees(s.psi_rad) % 360.0
        airspeed_mps, alt_m = s.airspeed_ftps * FT_TO_M, s.altitude_ft * FT_TO_M
        return [m.MAVLink_attitude_message(boot_ms, s.phi_rad, s.theta_rad, s.psi_rad, s.p_radps, s.q_radps, s.r_radps),
                m.MAVLink_global_position_int_message(boot_ms, int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                      int(round(alt_m * 1000)), int(round(alt_m * 1000)), 0, 0, 0,
                                                      int(round(heading_deg * 100)) % 36000),
                m.MAVLink_vfr_hud_message(airspeed_mps, airspeed_mps, int(heading_deg) % 360,
                                          int(round(100 * min(max(s.throttle_frac, 0.0), 1.0))), alt_m, 0.0)]

    def statustext(self, severity: int, text: str):
        return self.m.MAVLink_statustext_message(severity, text[:50].encode(), 0, 0)

    def inbound(self, datagram: bytes) -> list[tuple[str, object]]:
        """(target service, message) for each message of a GCS datagram the stack answers."""
        out = []
        for msg in self.codec.decode(datagram):
            kind = msg.get_type()
            target = "fcc" if kind in TO_FCC else "plant" if kind in TO_PLANT else None
            if target is None:
                self.ignored["gcs_own" if kind in GCS_OWN else f"unsupported:{kind}"] += 1
            elif getattr(msg, "target_system", self.vid) not in (self.vid, 0):
                self.ignored["other_system"] += 1
            else:
                out.append((target, msg))
        return out


class MavlinkBridge:
    """The UDP endpoint of one vehicle; `send_*` from the ground station, a thread for the GCS."""

    def __init__(self, bus, vehicle_id: int, gcs: tuple[str, int] = DEFAULT_GCS, telemetry_hz: float = 10.0):
        self.bus, self.vid, self.gcs = bus, vehicle_id, gcs
        self.translator = GcsTranslator(vehicle_id, telemetry_hz)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("0.0.0.0", 0))
        self.sock.settimeout(0.2)
        self.sent = 0
        self.forwarded: Counter[str] = Counter()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._last_heartbeat = 0.0
        for key in (keys.fcc_params(vehicle_id), keys.command_ack(vehicle_id, "plant"),
                    keys.command_ack(vehicle_id, "fcc")):
            bus.subscribe(key, self._on_answer)
        self._thread = threading.Thread(target=self._receive, name="mavlink-bridge", daemon=True)
        self._thread.start()

    def _send(self, *msgs) -> None:
        with self._lock:
            try:
                self.sock.sendto(self.translator.codec.encode(*msgs), self.gcs)
                self.sent += len(msgs)
            except OSError as exc:             # no GCS yet, or the network went away: counted
                self.bus.codec.reject("bridge_send", str(exc))

    def on_state(self, state: PlantState) -> None:
        now = time.monotonic()
        if now - self._last_heartbeat >= 1.0:
            self._last_heartbeat = now
            self._send(self.translator.heartbeat())
        msgs = self.translator.telemetry(state)
        if msgs:
            self._send(*msgs)

    def on_alert(self, severity: int, text: str) -> None:
        self._send(self.translator.statustext(severity, text))

    def _on_answer(self, _key: str, msgs) -> None:
        """PARAM_VALUE and COMMAND_ACK from the services, re-sent as the vehicle."""
        answers = [msg for msg in msgs if msg.get_type() in ("PARAM_VALUE", "COMMAND_ACK")]
        if answers:
            self._send(*answers)

    def _receive(self) -> None:
        while not self._stop.is_set():
            try:
                datagram, _sender = self.sock.recvfrom(65535)
            except socket.timeout:
                continue
            except OSError:
                return
            for target, msg in self.translator.inbound(datagram):
                self.forwarded[msg.get_type()] += 1
                self.bus.put(keys.command(self.vid, target), self.bus.codec.encode(msg))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.sock.close()
        log.info("bridge: %d messages sent to %s:%d, forwarded %s, ignored %s, rejected %s", self.sent,
                 *self.gcs, dict(self.forwarded), dict(self.translator.ignored), dict(self.translator.codec.rejections))
