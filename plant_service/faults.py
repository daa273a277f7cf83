"""The fault manager: the one owner of the plant's fault state.

Every way of changing a fault (a schedule in the scenario, a bus command) goes through here; the
model reads only `active` (an immutable ActiveFaults). Changes take effect at a sample boundary,
so a lockstep run is deterministic whatever the wall-clock timing of a command. As in PX4's
failure-injection manager, `active` is rebuilt only when something changes.

Fault kinds (dissertation §2.1):
- damage: a model damage case (0 = none);
- actuator failure (2.1.16), per surface: u = (1 − σ) v + σ ū with
  lock (ū = the position at onset), hard_over (ū = a position limit, value = +1 upper / −1 lower),
  float (zero hinge moment: the surface trails at 0° in the local flow, reached with the servo's
  own lag — the simple model chosen here), loss (effectiveness × value, 0 ≤ value < 1);
- sensor uncertainty (2.1.17), per published channel: z = k·x + b + b_f·sin(ω t) + drift·t,
  or stuck at the value at onset, plus white noise of a given σ (seeded);
- wind: constant wind and Dryden turbulence (Wind), a disturbance rather than a fault.
"""

from __future__ import annotations

import logging
import math
from typing import Any
from dataclasses import dataclass, field, replace
from types import MappingProxyType

import numpy as np

from ftc_bus.ranges import NonNegative, Positive

log = logging.getLogger(__name__)

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3

ACTUATOR_MODES = ("lock", "hard_over", "float", "loss")


@dataclass(frozen=True)
class ActuatorFault:
    mode: str
    value: float = 0.0

    def __post_init__(self):
        if self.mode not in ACTUATOR_MODES:
            raise ValueError(f"actuator failure mode must be one of {ACTUATOR_MODES}, got {self.mode!r}")
        if self.mode == "loss" and not 0.0 <= self.value < 1.0:
            raise ValueError(f"loss of effectiveness needs 0 <= remaining fraction < 1, got {self.value}")
        if self.mode == "hard_over" and self.value not in (-1.0, 1.0):
            raise ValueError(f"hard-over needs value +1 (upper limit) or -1 (lower limit), got {self.value}")


@dataclass(frozen=True)
class SensorFault:
    gain: Positive = 1.0              # k_s > 0
    bias: float = 0.0                 # b, in the channel's unit
    signal_bias: float = 0.0          # b_f, times the known signal sin(ω t)
    signal_freq_radps: float = 0.0
    drift_per_s: float = 0.0
    stuck: bool = False
    noise_std: NonNegative = 0.0

    def __post_init__(self):
        values = (self.gain, self.bias, self.signal_bias, self.signal_freq_radps, self.drift_per_s, self.noise_std)
        if not all(math.isfinite(v) for v in values) or self.gain <= 0 or self.noise_std < 0:
            raise ValueError(f"sensor fault needs finite values, gain > 0 and noise_std >= 0: {self}")


@dataclass(frozen=True)
class Wind:
    """Constant wind (NED, ft/s, the direction the air moves to) plus Dryden turbulence in body axes
    (plant_service.gtm.turbulence) with standard deviations sigma_* [ft/s] and one scale length [ft],
    plus a periodic gust periodic_*_ftps · sin(periodic_freq_radps · t) (NED, t the simulated time):
    a disturbance of known frequency, the model of chapter 9 (9.1.2)."""

    north_ftps: float = 0.0
    east_ftps: float = 0.0
    down_ftps: float = 0.0
    sigma_u_ftps: NonNegative = 0.0
    sigma_v_ftps: NonNegative = 0.0
    sigma_w_ftps: NonNegative = 0.0
    scale_length_ft: Positive = 1750.0
    periodic_north_ftps: float = 0.0
    periodic_east_ftps: float = 0.0
    periodic_down_ftps: float = 0.0
    periodic_freq_radps: float = 0.0

    def __post_init__(self):
        values = (self.north_ftps, self.east_ftps, self.down_ftps, self.sigma_u_ftps, self.sigma_v_ftps,
                  self.sigma_w_ftps, self.scale_length_ft, *self.periodic_ftps, self.periodic_freq_radps)
        if not all(math.isfinite(v) for v in values) or min(values[3:6]) < 0 or self.scale_length_ft <= 0:
            raise ValueError(f"wind needs finite values, sigmas >= 0 and a positive scale length: {self}")
        if any(self.periodic_ftps) and not self.periodic_freq_radps > 0:
            raise ValueError(f"a periodic gust needs a frequency > 0 rad/s: {self}")

    @property
    def periodic_ftps(self) -> tuple[float, float, float]:
        return self.periodic_north_ftps, self.periodic_east_ftps, self.periodic_down_ftps

    def ned_ftps(self, time_s: float) -> np.ndarray:
        """The wind velocity at time_s without the turbulence, NED [ft/s]."""
        return (np.array([self.north_ftps, self.east_ftps, self.down_ftps])
                + np.array(self.periodic_ftps) * math.sin(self.periodic_freq_radps * time_s))


@dataclass(frozen=True)
class ActiveFaults:
    damage_case: int = 0
    wind: Wind | None = None
    actuators: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    sensors: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))   # channel -> (fault, onset_usec)

    def __deepcopy__(self, memo) -> "ActiveFaults":
        return self          # immutable all the way down (frozen faults in read-only mappings)


NO_FAULTS = ActiveFaults()


@dataclass(frozen=True, order=True)
class ScheduledFault:
    """At time_usec set (fault) or clear (fault None) one target: 'damage', an actuator surface
    name, or a sensor channel (PlantState field)."""

    time_usec: int
    kind: str = field(compare=False)   # "damage" | "actuator" | "sensor" | "sensor_signal" | "wind" | "wind_periodic"
    target: str = field(compare=False, default="")
    fault: Any = field(compare=False, default=None)   # ActuatorFault | SensorFault | Wind | a case | (values)


class FaultManager:
    def __init__(self, damage_cases: dict[int, str], schedule: list[ScheduledFault] | None = None,
                 actuator_names: tuple[str, ...] = (), sensor_channels: tuple[str, ...] = (),
                 supports_wind: bool = False):
        self.damage_cases = dict(damage_cases)
        self.supports_wind = supports_wind
        self.actuator_names = tuple(actuator_names)
        self.sensor_channels = tuple(sensor_channels)
        self.active = NO_FAULTS
        self.history: list[tuple[int, str, str, object]] = []   # (time_usec, kind, target, fault) of every change
        self._schedule = sorted(schedule or [])
        self._pending: list[ScheduledFault] = []
        for item in self._schedule:
            problem = self._check(item)
            if problem:
                raise ValueError(f"scheduled fault at t={item.time_usec / 1e6} s: {problem}")

    @property
    def active_damage(self) -> int:
        return self.active.damage_case

    def _check(self, item: ScheduledFault) -> str | None:
        if item.kind == "damage":
            case = 0 if item.fault is None else item.fault
            return None if case == 0 or case in self.damage_cases else \
                f"damage case {case} is not supported by this model; known cases: {sorted(self.damage_cases)}"
        if item.kind == "actuator":
            return None if item.target in self.actuator_names else \
                f"no actuator {item.target!r} in this model; known: {list(self.actuator_names)}"
        if item.kind in ("sensor", "sensor_signal"):
            return None if item.target in self.sensor_channels else \
                f"no sensor channel {item.target!r}; known: {list(self.sensor_channels)}"
        if item.kind in ("wind", "wind_periodic"):
            return None if self.supports_wind else "this model has no air data: wind is not simulated"
        return f"unknown fault kind {item.kind!r}"

    def request(self, item: ScheduledFault) -> int:
        """A bus command: queue the change for the next sample boundary. Returns a MAV_RESULT."""
        problem = self._check(item)
        if problem:
            log.warning("fault request refused: %s", problem)
            return MAV_RESULT_UNSUPPORTED
        self._pending.append(item)
        return MAV_RESULT_ACCEPTED

    def request_damage(self, case: int) -> int:
        return self.request(ScheduledFault(0, "damage", "damage", case))

    def _apply(self, item: ScheduledFault, time_usec: int) -> None:
        a = self.active
        if item.kind == "damage":
            a = replace(a, damage_case=int(item.fault or 0))
        elif item.kind == "wind":
            a = replace(a, wind=item.fault)
        elif item.kind == "wind_periodic":       # (amplitudes NED, ω) onto the wind, the rest kept
            (north, east, down), freq = item.fault
            wind = replace(a.wind or Wind(), periodic_north_ftps=north, periodic_east_ftps=east,
                           periodic_down_ftps=down, periodic_freq_radps=freq)
            a = replace(a, wind=None if wind == Wind() else wind)
        elif item.kind == "actuator":
            actuators = dict(a.actuators)
            if item.fault is None:
                actuators.pop(item.target, None)
            else:
                actuators[item.target] = item.fault
            a = replace(a, actuators=MappingProxyType(actuators))
        else:
            sensors = dict(a.sensors)
            fault, onset_usec = item.fault, time_usec
            if item.kind == "sensor_signal":      # (b_f, ω) onto the channel's uncertainty, the rest kept
                current, onset_usec = sensors.get(item.target, (SensorFault(), time_usec))
                fault = replace(current, signal_bias=item.fault[0], signal_freq_radps=item.fault[1])
                fault = None if fault == SensorFault() else fault
            if fault is None:
                sensors.pop(item.target, None)
            else:
                sensors[item.target] = (fault, onset_usec)
            a = replace(a, sensors=MappingProxyType(sensors))
        if a != self.active:
            self.active = a
            self.history.append((time_usec, item.kind, item.target, item.fault))
            log.info("t=%.3f s: %s %s -> %s", time_usec / 1e6, item.kind, item.target, item.fault)

    def at_sample(self, time_usec: int) -> bool:
        """Apply what is due at this sample boundary; True if the active fault set changed."""
        before = self.active
        while self._schedule and self._schedule[0].time_usec <= time_usec:
            self._apply(self._schedule.pop(0), time_usec)
        while self._pending:
            self._apply(self._pending.pop(0), time_usec)
        return self.active is not before
