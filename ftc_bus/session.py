"""Zenoh session factory.

Embedded default (one machine): every service is a Zenoh *peer* with multicast scouting off. One
service (the plant, the clock master) listens on an explicit loopback endpoint, the hub; the
others connect to it and, through gossip, directly to each other (a full peer mesh on loopback, no
router hop on the lockstep path). Multi-host: a JSON config file names the mode (peer, client,
router) and the endpoints; the same code runs both.

Config file format (JSON):
    {"mode": "client", "connect": ["tcp/10.0.0.1:7447"], "listen": [],
     "zenoh": {"transport/link/tx/lease": 1000}}     # optional raw Zenoh settings, key -> value
or a native Zenoh configuration file (`*.json5`, the format zenohd reads; compose/zenoh/ has the
multi-host ones: mutual TLS, access control), used as it is after Zenoh itself has validated it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from ftc_bus.errors import ConfigError
from ftc_bus.files import read_json_object

DEFAULT_HUB = "tcp/127.0.0.1:7447"
HUB_ENV = "FTC_BUS_HUB"
CONFIG_ENV = "FTC_BUS_CONFIG"
MODES = ("peer", "client", "router")


class BusConfigError(ConfigError):
    pass


@dataclass
class BusConfig:
    mode: str = "peer"
    listen: list[str] = field(default_factory=list)
    connect: list[str] = field(default_factory=list)
    zenoh: dict = field(default_factory=dict)
    native_file: str | None = None          # a Zenoh json5 config file: everything else is ignored

    def validate(self) -> "BusConfig":
        if self.mode not in MODES:
            raise BusConfigError(f"bus mode must be one of {MODES}, got {self.mode!r}")
        for ep in self.listen + self.connect:
            if not isinstance(ep, str) or "/" not in ep:
                raise BusConfigError(f"bad Zenoh endpoint {ep!r} (expected e.g. 'tcp/127.0.0.1:7447')")
        return self


# A peer started before the hub listens retries its connection; Zenoh's default backoff (1 s, 2 s,
# 4 s ...) measured 4.0 s from the hub's start to the first delivery, longer than a whole lockstep
# test flight. On loopback, retry every 50-200 ms instead.
CONNECT_RETRY = {"connect/retry": {"period_init_ms": 50, "period_max_ms": 200, "period_increase_factor": 2}}


def embedded(is_hub: bool, hub: str | None = None) -> BusConfig:
    """The single-machine default: the hub listens on `hub`, every other peer connects to it."""
    hub = hub or os.environ.get(HUB_ENV, DEFAULT_HUB)
    if is_hub:
        return BusConfig("peer", listen=[hub]).validate()
    return BusConfig("peer", listen=["tcp/127.0.0.1:0"], connect=[hub], zenoh=dict(CONNECT_RETRY)).validate()


def load(path: str | os.PathLike) -> BusConfig:
    """Read a bus config file; BusConfigError names what is wrong."""
    if str(path).endswith(".json5"):
        try:
            conf = zenoh.Config.from_file(str(path))
            mode = json.loads(conf.get_json("mode"))
        except Exception as exc:     # zenoh raises ZError with the parser's message
            raise BusConfigError(f"bad Zenoh config {path}: {exc}") from exc
        return BusConfig(mode, native_file=str(Path(path).resolve())).validate()
    raw = read_json_object(path, BusConfigError, "bus config")
    unknown = set(raw) - {"mode", "listen", "connect", "zenoh"}
    if unknown:
        raise BusConfigError(f"bus config {path}: unknown keys {sorted(unknown)}")
    return BusConfig(raw.get("mode", "peer"), list(raw.get("listen", [])), list(raw.get("connect", [])),
                     dict(raw.get("zenoh", {}))).validate()


def resolve(is_hub: bool, config_path: str | None = None) -> BusConfig:
    """A config file (argument or FTC_BUS_CONFIG) if given, else the embedded default."""
    path = config_path or os.environ.get(CONFIG_ENV)
    return load(path) if path else embedded(is_hub)


def open_session(cfg: BusConfig) -> zenoh.Session:
    if cfg.native_file:
        return zenoh.open(zenoh.Config.from_file(cfg.native_file))
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(cfg.mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(cfg.listen))
    conf.insert_json5("connect/endpoints", json.dumps(cfg.connect))
    for key, value in cfg.zenoh.items():
        conf.insert_json5(key, json.dumps(value))
    return zenoh.open(conf)


def write_peer_config(path, hub: str) -> str:
    """A bus config file for services that connect, as peers, to the router listening on `hub`;
    returns its absolute path (what --bus-config takes)."""
    path = Path(path)
    path.write_text(json.dumps({"mode": "peer", "connect": [hub], "listen": ["tcp/127.0.0.1:0"],
                                "zenoh": dict(CONNECT_RETRY)}))
    return str(path.resolve())
