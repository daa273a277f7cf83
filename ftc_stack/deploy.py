"""Multi-host helpers: `ftc router` (the Zenoh router of a deployment) and `ftc health` (a
container health check on the stack's own liveliness tokens).

No zenohd is published in the registries this project installs from (Debian, PyPI), so the router
is a Zenoh session opened in router mode from Python: Zenoh's own routing, access control and TLS,
configured by the same json5 file zenohd would read (compose/zenoh/router.json5).
"""

from __future__ import annotations

import signal
import sys
import threading

from ftc_bus import keys, session


def router(args) -> int:
    """Serve as the deployment's Zenoh router until SIGINT or SIGTERM."""
    try:
        cfg = session.load(args.config)
        if cfg.mode != "router":
            raise session.BusConfigError(f"{args.config}: mode is {cfg.mode!r}; a router config needs \"router\"")
        node = session.open_session(cfg)
    except Exception as exc:      # BusConfigError, or Zenoh refusing the config (e.g. a missing certificate)
        print(f"ftc router: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    token = node.liveliness().declare_token(f"{keys.ROOT}/router/alive")
    print(f"ftc router: Zenoh router {node.zid()} serving ({args.config})", flush=True)
    try:
        while not stop.wait(0.5):
            pass
    finally:
        token.undeclare()
        node.close()
    return 0


def health(args) -> int:
    """Exit 0 when the service's liveliness token (or the router's, for --service router) is
    visible on the bus within the timeout, 1 when it is not, 2 when the bus cannot be reached."""
    key = (f"{keys.ROOT}/router/alive" if args.service == "router"
           else keys.liveliness(args.vehicle, args.service))
    try:
        node = session.open_session(session.resolve(is_hub=False, config_path=args.bus_config))
    except Exception as exc:
        print(f"ftc health: cannot reach the bus: {exc}", file=sys.stderr)
        return 2
    try:
        found = any(r.ok is not None for r in node.liveliness().get(key, timeout=args.timeout))
    finally:
        node.close()
    print(f"ftc health: {key} {'alive' if found else 'not seen'}")
    return 0 if found else 1
