"""What a campaign does to the aircraft, as bus commands: each fault of a scenario (onset and
optional clear) becomes the command an operator would send (plant_service.fault_commands), due at
a sample boundary. The runner holds the plant at that boundary (it is a granting lockstep
participant), sends the command, checks the COMMAND_ACK, then lets the plant go on: the fault
takes effect at exactly the same sample in every run."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ftc_bus import dialect
from plant_service import fault_commands
from plant_service.trim import sensor_channels


@dataclass(frozen=True)
class Injection:
    sample: int                 # k: the fault is active from t = kT (sensor faults show in state k)
    time_s: float               # kT
    kind: str                   # damage | actuator | sensor | wind
    target: str
    what: str                   # for logs and the report: "damage case 4", "clear ELLOB"
    command: int                # MAV_CMD id
    params: tuple[float, ...]


def _sample_at(t_s: float, period_s: float) -> int:
    """The first sample boundary at or after t (as the plant's own schedule applies faults)."""
    return max(0, math.ceil(t_s / period_s - 1e-9))


def schedule(sc, model) -> list[Injection]:
    """Every onset and clear of the scenario's faults as commands, in time order (stable)."""
    m = dialect.load()
    servos = tuple(getattr(model, "actuator_names", ()))
    channels = sensor_channels(sc.plant_config())
    events = [(d.at_s, "damage", "damage", d.case) for d in sc.damage]
    events += [(d.clear_s, "damage", "damage", None) for d in sc.damage if d.clear_s is not None]
    events += [(e.at_s, e.kind, e.target, e.fault) for e in sc.faults]
    events += [(e.clear_s, e.kind, e.target, None) for e in sc.faults if e.clear_s is not None]
    out = []
    for t_s, kind, target, fault in sorted(events, key=lambda ev: ev[0]):
        try:
            commands = fault_commands.commands_for(m, kind, target, fault, servos, channels)
        except fault_commands.Unsupported as exc:
            raise fault_commands.Unsupported(f"faults: {kind} on {target}: {exc}") from None
        if kind == "damage":
            what = f"damage case {fault}" if fault else "clear damage"
        else:
            what = f"{kind} {target}: {fault}" if fault is not None else f"clear {kind} {target}"
        k = _sample_at(t_s, sc.period_s)
        for i, (command, params) in enumerate(commands):
            part = f" ({i + 1}/{len(commands)})" if len(commands) > 1 else ""
            out.append(Injection(k, k * sc.period_s, kind, target, what + part, command, params))
    return out
