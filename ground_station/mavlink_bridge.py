"""MAVLink bridge: the stack's vehicles to standard ground-control software over one UDP endpoint.

Out (to the GCS, default udp 127.0.0.1:14550, the port QGroundControl and MAVProxy listen on):
HEARTBEAT once a second (fixed wing), and from each state sample, at most `telemetry_hz`:
ATTITUDE, GLOBAL_POSITION_INT and VFR_HUD; every alert as STATUSTEXT with its MAV_SEVERITY; the
FCC's PARAM_VALUE answers and the services' COMMAND_ACKs. Everything is sent as its vehicle
(system id = vehicle id, component MAV_COMP_ID_AUTOPILOT1), re-encoded, never the bus's frames.

In (from the GCS, on the same socket): the parameter protocol (PARAM_REQUEST_LIST,
PARAM_REQUEST_READ, PARAM_SET) and SET_ATTITUDE_TARGET go to the FCC, COMMAND_LONG to the plant
(fault injection, FTC_CMD_*), each re-encoded by the ground station's bus codec: the services
validate them as every command (unknown command: MAV_RESULT_UNSUPPORTED; refused parameter: the
value in effect comes back). A message goes to the vehicle its target_system names (0: every
vehicle). Messages addressed to no vehicle of the bridge, messages a GCS sends that ask
nothing of the vehicle (its HEARTBEAT) and any other type are counted, not forwarded; malformed
datagrams are counted by the bridge's codec (never raised).

`GcsTranslator` (one per vehicle: its outgoing messages) and `GcsRouter` (incoming) are the pure
part; `MavlinkBridge` owns the socket.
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
DEFAULT_BIND = "127.0.0.1"          # the bridge listens on localhost unless told otherwise
AUTOPILOT_COMPONENT = 1          # MAV_COMP_ID_AUTOPILOT1
TO_FCC = ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET", "SET_ATTITUDE_TARGET")
TO_PLANT = ("COMMAND_LONG",)
GCS_OWN = ("HEARTBEAT", "SYSTEM_TIME", "TIMESYNC", "REQUEST_DATA_STREAM")   # ask nothing the stack can do


class GcsTranslator:
    """One vehicle's messages to the GCS."""

    def __init__(self, vehicle_id: int, telemetry_hz: float = 10.0):
        if not telemetry_hz > 0:
            raise ValueError(f"bridge telemetry rate must be > 0 Hz, got {telemetry_hz}")
        self.vid = vehicle_id
        self.codec = Codec(vehicle_id, AUTOPILOT_COMPONENT, name=f"bridge-{vehicle_id}")   # encodes as the vehicle
        self.m = self.codec.messages
        self.min_interval_usec = int(1e6 / telemetry_hz)
        self._next_usec = 0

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


class GcsRouter:
    """What a GCS sends, to the vehicle and service that answer it."""

    def __init__(self, vehicle_ids):
        self.vehicle_ids = tuple(vehicle_ids)
        self.codec = Codec(0, AUTOPILOT_COMPONENT, name="bridge")       # decodes any GCS
        self.ignored: Counter[str] = Counter()

    def inbound(self, datagram: bytes) -> list[tuple[int, str, object]]:
        """(vehicle id, target service, message) for each message of a GCS datagram the stack answers."""
        out = []
        for msg in self.codec.decode(datagram):
            kind = msg.get_type()
            target = "fcc" if kind in TO_FCC else "plant" if kind in TO_PLANT else None
            system = getattr(msg, "target_system", 0)
            vids = self.vehicle_ids if system == 0 else (system,) if system in self.vehicle_ids else ()
            if target is None:
                self.ignored["gcs_own" if kind in GCS_OWN else f"unsupported:{kind}"] += 1
            elif not vids:
                self.ignored["other_system"] += 1
            else:
                out += [(vid, target, msg) for vid in vids]
        return out


class MavlinkBridge:
    """The UDP endpoint of the vehicles; `on_*` from the ground station, a thread for the GCS."""

    def __init__(self, bus, vehicle_ids, gcs: tuple[str, int] = DEFAULT_GCS, telemetry_hz: float = 10.0,
                 bind_host: str = DEFAULT_BIND):
        """bind_host: the only interface the vehicles' UDP endpoint listens on (localhost by default;
        a GCS on another machine needs the interface that reaches it, or 0.0.0.0 for all).
        OSError when it cannot be bound."""
        self.bus, self.gcs = bus, gcs
        self.translators = {vid: GcsTranslator(vid, telemetry_hz) for vid in vehicle_ids}
        self.router = GcsRouter(vehicle_ids)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((bind_host, 0))
        except OSError:
            self.sock.close()
            raise
        self.sock.settimeout(0.2)
        self.sent = 0
        self.forwarded: Counter[str] = Counter()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._last_heartbeat = dict.fromkeys(self.translators, 0.0)
        for vid in self.translators:
            for key in (keys.fcc_params(vid), keys.command_ack(vid, "plant"), keys.command_ack(vid, "fcc")):
                bus.subscribe(key, self._on_answer)
        self._thread = threading.Thread(target=self._receive, name="mavlink-bridge", daemon=True)
        self._thread.start()

    def _send(self, vid: int, *msgs) -> None:
        with self._lock:
            try:
                self.sock.sendto(self.translators[vid].codec.encode(*msgs), self.gcs)
                self.sent += len(msgs)
            except OSError as exc:             # no GCS yet, or the network went away: counted
                self.bus.codec.reject("bridge_send", str(exc))

    def on_state(self, vid: int, state: PlantState) -> None:
        now = time.monotonic()
        if now - self._last_heartbeat[vid] >= 1.0:
            self._last_heartbeat[vid] = now
            self._send(vid, self.translators[vid].heartbeat())
        msgs = self.translators[vid].telemetry(state)
        if msgs:
            self._send(vid, *msgs)

    def on_alert(self, vid: int, severity: int, text: str) -> None:
        self._send(vid, self.translators[vid].statustext(severity, text))

    def _on_answer(self, key: str, msgs) -> None:
        """PARAM_VALUE and COMMAND_ACK from the services, re-sent as their vehicle."""
        vid = keys.vehicle_of(key)
        answers = [msg for msg in msgs if msg.get_type() in ("PARAM_VALUE", "COMMAND_ACK")]
        if answers and vid in self.translators:
            self._send(vid, *answers)

    def _receive(self) -> None:
        while not self._stop.is_set():
            try:
                datagram, _sender = self.sock.recvfrom(65535)
            except socket.timeout:
                continue
            except OSError:
                return
            for vid, target, msg in self.router.inbound(datagram):
                self.forwarded[msg.get_type()] += 1
                self.bus.put(keys.command(vid, target), self.bus.codec.encode(msg))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.sock.close()
        log.info("bridge: %d messages sent to %s:%d, forwarded %s, ignored %s, rejected %s", self.sent,
                 *self.gcs, dict(self.forwarded), dict(self.router.ignored), dict(self.router.codec.rejections))
