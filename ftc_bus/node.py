"""What every service node needs from the bus: one session, a codec, subscribers that never let an
exception escape into Zenoh's threads, a liveliness token, a 1 Hz heartbeat, and a clean close on
every exit path (Zenoh hangs at exit with callback subscribers still declared: zenoh-python #434).
"""

from __future__ import annotations

import logging
import queue
import signal
import threading
from collections.abc import Callable

import zenoh

from ftc_bus import keys, messages
from ftc_bus.codec import Codec
from ftc_bus.messages import DecodeError
from ftc_bus.session import BusConfig, open_session

log = logging.getLogger(__name__)


class BusNode:
    """A service's presence on the bus. Use as a context manager, or call close()."""

    def __init__(self, service: str, vehicle_id: int, component_id: int, bus: BusConfig,
                 accept_system_ids=None, system_id: int | None = None):
        self.service = service
        self.vehicle_id = vehicle_id
        self.codec = Codec(system_id if system_id is not None else vehicle_id, component_id,
                           accept_system_ids, name=service)
        self.session = open_session(bus)
        self.stop_event = threading.Event()
        self.mav_state = self.codec.messages.MAV_STATE_ACTIVE
        self._entities: list = []
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._heartbeat_thread: threading.Thread | None = None
        self._closed = False
        self._put_lock = threading.Lock()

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
                  wanted: Callable[[str], bool] | None = None) -> None:
        """Call handler(key, decoded_messages) for every sample (on a key that `wanted` accepts,
        checked before any decoding); bad input is counted, never raised."""

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                sample_key = str(sample.key_expr)
                if wanted is not None and not wanted(sample_key):
                    return
                msgs = self.codec.decode(sample.payload.to_bytes())
                if msgs:
                    handler(sample_key, msgs)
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

    # -- liveness -----------------------------------------------------------------------------
    def declare_alive(self, vehicle_id: int | None = None):
        """Liveliness token ftc/<vid>/alive/<service>; declare it after the subscribers. Returned
        for a node that serves several vehicles in turn (undeclare it with `undeclare`)."""
        token = self.session.liveliness().declare_token(
            keys.liveliness(self.vehicle_id if vehicle_id is None else vehicle_id, self.service))
        self._entities.append(token)
        return token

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
