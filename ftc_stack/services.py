"""Entry points of the four services: argument handling, bus setup, clean shutdown.

Each service exits 0 on a completed run, 2 on a bad configuration (with a message naming the
problem), 1 on an aborted run or an internal failure (the traceback in its log), and always
undeclares its Zenoh entities and closes the session.
"""

from __future__ import annotations

import logging
import sqlite3
import sys
from pathlib import Path

from ftc_aircraft import operating_point
from ftc_bus import messages, session, signing, state_bundle
from ftc_bus.errors import ConfigError
from ftc_bus.node import BusNode
from ftc_stack import scenario as scenario_mod

log = logging.getLogger("ftc")
FCC_CLOSING_SAMPLE_WAIT_S = 2.0



def _setup_logging(service: str, level: str) -> None:
    logging.basicConfig(level=getattr(logging, level.upper(), logging.INFO),
                        format=f"%(asctime)s {service:<14} %(levelname)-7s %(message)s", stream=sys.stderr)


def run_service(service: str, args) -> int:
    _setup_logging(service, args.log_level)
    try:
        sc = scenario_mod.load(args.scenario)
        fleet = [sc] + [scenario_mod.load(p) for p in getattr(args, "vehicle", None) or ()]   # the ground station's
        bus_cfg = session.resolve(is_hub=(service == "plant"), config_path=args.bus_config)
        signing_key = signing.resolve_key(args.signing_key)
        op = None
        if service in ("fcc", "detector"):
            op = operating_point.read(args.operating_point)
    except ConfigError as exc:     # the scenario, the bus config, the key, the operating point
        print(f"ftc {service}: configuration error: {exc}", file=sys.stderr)
        return 2
    system_id = messages.GROUND_STATION_SYSTEM_ID if service == "ground_station" else sc.vehicle_id
    # the plant and the FCC take commands from the ground station (or the campaign runner)
    accept = ({sc.vehicle_id, messages.GROUND_STATION_SYSTEM_ID} if service in ("plant", "fcc")
              else {v.vehicle_id for v in fleet})
    bus = BusNode(service, sc.vehicle_id, messages.SERVICE_COMPONENTS[service], bus_cfg, accept_system_ids=accept,
                  system_id=system_id, signing_key=signing_key)
    try:
        bus.install_signal_handlers()
        state_bundle.warm_up()        # the codec's compiled kernels loaded before any sample arrives
        try:
            node = _build(service, fleet, op, bus, args)
        except ValueError as exc:
            # Built from the configuration alone, before the first sample: a setting the cores refuse
            # (DesignError, or a core's own check, the ones Scenario.preflight runs before a launch)
            # is a configuration error. Errors of the run itself are not caught here: exit 1.
            print(f"ftc {service}: refusing to start: {exc}", file=sys.stderr)
            return 2
        for v in fleet:              # after the subscribers: seeing the token means they exist
            if service != "plant":
                bus.watch_plant(v.vehicle_id)
            bus.declare_alive(v.vehicle_id)
        bus.start_heartbeat()
        try:
            return _run(service, node, bus)
        except Exception:
            log.exception("%s: internal failure", service)     # the traceback, in the service's log
            return 1
    finally:
        bus.close()


def _build(service: str, fleet, op, bus, args):
    """fleet: the scenario, and for the ground station those of the other vehicles it monitors."""
    sc = fleet[0]
    if service == "plant":
        from plant_service.node import PlantNode
        return PlantNode(sc.plant_node_config(), bus)
    if service == "fcc":
        from fcc_service.node import FccNode
        return FccNode(sc.fcc_node_config(), op, bus, checkpoint_path=args.checkpoint, resume=args.resume)
    if service == "detector":
        from detector_service.node import DetectorNode
        return DetectorNode(sc.detector_node_config(), op, bus)
    from ground_station.alert_history import AlertHistory
    from ground_station.dashboard import open_stream
    from ground_station.node import GroundStationNode
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        history = AlertHistory(args.alert_db or out_dir / "alerts.sqlite")
    except sqlite3.Error as exc:
        raise ConfigError(f"alert history {args.alert_db or out_dir / 'alerts.sqlite'}: {exc}") from exc
    vehicle_ids = [v.vehicle_id for v in fleet]
    # a restarted ground station keeps what its predecessor recorded: flight.1.rrd, flight.2.rrd, ...
    recording = next(p for p in (out_dir / f"flight{f'.{i}' if i else ''}.rrd" for i in range(1000))
                     if not p.exists())
    stream, url = open_stream(args.viewer, recording, vehicle_ids, args.connect, args.web_port,
                              args.grpc_port)
    if url:
        print(f"Rerun web viewer: {url}", flush=True)
    bridge = None
    if args.mavlink_bridge:
        from ground_station.mavlink_bridge import MavlinkBridge
        host, _, port = args.mavlink_bridge.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ConfigError(f"--mavlink-bridge: expected HOST:PORT, got {args.mavlink_bridge!r}")
        try:
            bridge = MavlinkBridge(bus, vehicle_ids, (host, int(port)), args.bridge_rate, args.bridge_bind)
        except OSError as exc:
            raise ConfigError(f"--bridge-bind {args.bridge_bind}: cannot listen there: {exc}") from exc
    return GroundStationNode([v.run_config() for v in fleet], bus, stream, out_dir,
                             print_alert=lambda line: print(line, flush=True),
                             history=history, serving_url=url, bridge=bridge)


def _run(service: str, node, bus) -> int:
    if service == "fcc":
        # The FCC works in its subscriber callback; here it only waits for the end of the run.
        while not bus.stop_event.is_set() and not node.finished.wait(0.2):
            if node.run_ended.is_set():       # the closing sample gets a moment to arrive, no more
                node.finished.wait(FCC_CLOSING_SAMPLE_WAIT_S)
                break
            gone = bus.plant_gone(node.vid)
            if gone:
                log.error("fcc: ending the run: %s", gone)
                return 1
        log.info("fcc done: %d samples missed, %d saturated, rejections %s", node.samples_missed,
                 node.saturated_samples, dict(bus.codec.rejections))
        return 0
    return node.run()
