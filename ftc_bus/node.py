"""What every service node needs from the bus: one session, a codec, subscribers that never let an
exception escape into Zenoh's threads, a liveliness token, a 1 Hz heartbeat, and a clean close on
every exit path (Zenoh hangs at exit with callback subscribers still declared: zenoh-python #434).

With a signing key, subscriptions made with `signed=True` (the command keys) admit only frames
that pass signing.SignatureCheck; every rejection is counted, and raised as a SECURITY alert on
ftc/<vid>/<service>/alerts (the first of each kind at once, then at most one per
SECURITY_ALERT_PERIOD_S with the count since the last).
"""

from __future__ import annotations

import logging
import queue
import signal
import threading
import time
from collections.abc import Callable

import zenoh

from ftc_bus import keys, messages, signing
from ftc_bus.codec import Codec
from ftc_bus.messages import DecodeError
from ftc_bus.session import BusConfig, open_session

log = logging.getLogger(__name__)
SECURITY_ALERT_PERIOD_S = 5.0
# A consumer (FCC, detector, ground station) ends its run by itself when the plant has left without an
# end-of-run status it saw, or never came up: a lost status must not leave it waiting for ever.
PLANT_GONE_S = 30.0             # beyond any link cut a run survives (the plant's token returns)
PLANT_NEVER_UP_S = 180.0        # beyond the campaign runner's start-up allowance (120 s)
GOODBYE_S = 0.05                # between the goodbye heartbeat and the tokens' end (keeps them in order)


class BusNode:
    """A service's presence on the bus. Use as a context manager, or call close()."""

    def __init__(self, service: str, vehicle_id: int, component_id: int, bus: BusConfig,
                 accept_system_ids=None, system_id: int | None = None, signing_key: bytes | None = None):
        """signing_key: commands this node sends are signed with it, and the command keys it
        subscribes to (signed=True) admit only frames signed with it."""
        self.service = service
        self.vehicle_id = vehicle_id
        self.codec = Codec(system_id if system_id is not None else vehicle_id, component_id,
                           accept_system_ids, name=service, signing_key=signing_key,
                           link_id=component_id)
        self.signature_check = signing.SignatureCheck(signing_key) if signing_key is not None else None
        self.sim_time_usec: Callable[[], int] = lambda: 0     # for the time of this node's alerts
        self._security: dict[str, tuple[int, float]] = {}      # kind -> (count not yet alerted, last alert wall)
        self._security_alerts = 0
        self.session = open_session(bus)
        self.stop_event = threading.Event()
        self.mav_state = self.codec.messages.MAV_STATE_ACTIVE
        self._entities: list = []
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._heartbeat_thread: threading.Thread | None = None
        self._closed = False
        self._put_lock = threading.Lock()
        self._plant_gone_since: dict[int, tuple[float | None, bool]] = {}

    # -- publishing ---------------------------------------------------------------------------
    def publisher(self, key: str) -> zenoh.Publisher:
        if key not in self._publishers:
            pub = self.session.declare_publisher(
                key, congestion_control=zenoh.CongestionControl.BLOCK,
                reliability=zenoh.Reliability.RELIABLE, express=True)
            self._publishers[key] = pub
            self._entities.append(pub)
        return self._publishers[key]

    def put(self, key: str, payload: bytes) -> None:
        with self._put_lock:
            self.publisher(key).put(payload)

    # -- subscribing --------------------------------------------------------------------------
    def subscribe(self, key: str, handler: Callable[[str, list], None],
                  wanted: Callable[[str], bool] | None = None, signed: bool = False) -> None:
        """Call handler(key, decoded_messages) for every sample (on a key that `wanted` accepts,
        checked before any decoding); bad input is counted, never raised. signed: with a signing
        key, only correctly signed, fresh frames get through (a command key)."""
        verify = self._verify if signed and self.signature_check is not None else None
        self._subscribe(key, handler, lambda payload: self.codec.decode(payload, verify), wanted)

    def subscribe_states(self, key: str, handler: Callable[[str, messages.PlantState], None]) -> None:
        """Call handler(key, state) for every plant/state sample, decoded by
        messages.decode_state_payload (straight from the frames when they are well formed)."""
        self._subscribe(key, handler, lambda payload: messages.decode_state_payload(self.codec, payload))

    def _subscribe(self, key: str, handler, decode, wanted=None) -> None:
        def on_sample(sample: zenoh.Sample) -> None:
            try:
                sample_key = str(sample.key_expr)
                if wanted is not None and not wanted(sample_key):
                    return
                decoded = decode(sample.payload.to_bytes())
                if decoded:
                    handler(sample_key, decoded)
            except DecodeError as exc:
                self.codec.reject(exc.kind, exc.detail)
            except Exception as exc:  # a bug in a handler must not kill Zenoh's thread
                self.codec.reject("handler_error", f"{type(exc).__name__}: {exc}")
                log.exception("%s: handler for %s failed", self.service, key)

        self._entities.append(self.session.declare_subscriber(key, on_sample))

    def subscribe_queue(self, key: str) -> "queue.SimpleQueue[tuple[str, list]]":
        """Decoded messages of every sample on `key`, in arrival order, for a service loop."""
        q: queue.SimpleQueue = queue.SimpleQueue()
        self.subscribe(key, lambda k, msgs: q.put((k, msgs)))
        return q

    def _verify(self, frame: bytes) -> str | None:
        assert self.signature_check is not None          # subscribe() verifies only with a key
        refused = self.signature_check(frame)
        if refused is not None:
            self._security_rejection(refused)
        return refused

    def _security_rejection(self, kind: str) -> None:
        """Count a rejected command; raise a SECURITY alert when one is due (rate-limited per kind)."""
        with self._put_lock:
            pending, last = self._security.get(kind, (0, -float("inf")))
            pending += 1
            now = time.monotonic()
            if now - last < SECURITY_ALERT_PERIOD_S:
                self._security[kind] = (pending, last)
                return
            self._security[kind] = (0, now)
            self._security_alerts += 1
        m = self.codec.messages
        t_usec = self.sim_time_usec()
        text = f"SECURITY: {pending} {kind.replace('_', ' ')} command{'s' if pending > 1 else ''} rejected"
        log.error("%s: %s", self.service, text)
        self.put(keys.alerts(self.vehicle_id, self.service), messages.encode_alert(self.codec, messages.Alert(
            time_usec=t_usec, onset_usec=t_usec, alert_id=self._security_alerts, severity=m.MAV_SEVERITY_ALERT,
            kind=m.FTC_FAULT_KIND_SECURITY, state=m.FTC_ALERT_STATE_RAISED, source=self.service, text=text[:50],
            statistic=float(pending), component=signing.REJECTION_KINDS.index(kind) + 1)))

    # -- liveness -----------------------------------------------------------------------------
    def declare_alive(self, vehicle_id: int | None = None):
        """Liveliness token ftc/<vid>/alive/<service>; declare it after the subscribers. Returned
        for a node that serves several vehicles in turn (undeclare it with `undeclare`)."""
        token = self.session.liveliness().declare_token(
            keys.liveliness(self.vehicle_id if vehicle_id is None else vehicle_id, self.service))
        self._entities.append(token)
        return token

    def watch_liveliness(self, vehicle_id: int, on_change: Callable[[str, bool], None]) -> None:
        """on_change(service, alive) for every token under ftc/<vid>/alive/ that appears (alive,
        those already there included) or disappears (a killed process's within milliseconds, a
        frozen or cut-off one's at lease expiry)."""

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                on_change(str(sample.key_expr).rsplit("/", 1)[-1], sample.kind == zenoh.SampleKind.PUT)
            except Exception:  # never into Zenoh's thread
                log.exception("%s: liveliness handler failed", self.service)

        self._entities.append(self.session.liveliness().declare_subscriber(
            keys.liveliness(vehicle_id, "*"), on_sample, history=True))

    def watch_plant(self, vehicle_id: int) -> None:
        """Follow vehicle_id's plant token, for plant_gone."""
        self._plant_gone_since[vehicle_id] = (time.monotonic(), False)    # (since, ever seen)

        def on_change(service: str, alive: bool) -> None:
            if service == "plant":
                self._plant_gone_since[vehicle_id] = (None if alive else time.monotonic(), True)

        self.watch_liveliness(vehicle_id, on_change)

    def plant_gone(self, vehicle_id: int) -> str | None:
        """Why to stop waiting for vehicle_id's plant (watch_plant), or None: it is on the bus, or it
        left less than PLANT_GONE_S ago, or it has not come up for less than PLANT_NEVER_UP_S."""
        since, seen = self._plant_gone_since.get(vehicle_id, (None, True))
        if since is None:
            return None
        limit = PLANT_GONE_S if seen else PLANT_NEVER_UP_S
        if time.monotonic() - since < limit:
            return None
        return (f"the plant of vehicle {vehicle_id} left {limit:.0f} s ago without an end of run we saw" if seen
                else f"the plant of vehicle {vehicle_id} did not come up within {limit:.0f} s")

    def undeclare(self, entity) -> None:
        if entity in self._entities:
            self._entities.remove(entity)
            entity.undeclare()

    def start_heartbeat(self, period_s: float = 1.0) -> None:
        key = keys.heartbeat(self.vehicle_id, self.service)

        def run() -> None:
            while not self.stop_event.wait(period_s):
                try:
                    self.put(key, messages.encode_heartbeat(self.codec, self.mav_state))
                except Exception:  # session closing under us
                    return

        self.put(key, messages.encode_heartbeat(self.codec, self.mav_state))
        self._heartbeat_thread = threading.Thread(target=run, name=f"{self.service}-heartbeat", daemon=True)
        self._heartbeat_thread.start()

    def participants_alive(self, vehicle_id: int | None = None) -> set[str]:
        """Names of the services whose liveliness tokens are visible for a vehicle."""
        vid = self.vehicle_id if vehicle_id is None else vehicle_id
        names = set()
        for reply in self.session.liveliness().get(f"ftc/{vid}/alive/*", timeout=1.0):
            if reply.ok is not None:
                names.add(str(reply.ok.key_expr).rsplit("/", 1)[-1])
        return names

    # -- lifecycle ----------------------------------------------------------------------------
    def install_signal_handlers(self) -> None:
        """SIGINT and SIGTERM set stop_event (background children ignore SIGINT, so both)."""
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: self.stop_event.set())

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.stop_event.set()
        if self._heartbeat_thread is not None:
            self._heartbeat_thread.join(timeout=2.0)
            try:   # goodbye: a last heartbeat saying MAV_STATE_POWEROFF, so the token's end is no loss
                self.put(keys.heartbeat(self.vehicle_id, self.service),
                         messages.encode_heartbeat(self.codec, self.codec.messages.MAV_STATE_POWEROFF))
                time.sleep(GOODBYE_S)
            except Exception:
                pass
        for entity in reversed(self._entities):
            try:
                entity.undeclare()
            except Exception:
                pass
        self._entities.clear()
        self.session.close()

    def __enter__(self) -> "BusNode":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
