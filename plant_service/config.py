"""What the plant service flies (typed, checked by ftc_stack.scenario when a scenario is read):
the model and its options, the scheduled faults, the sensors, the operating-point changes."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ftc_bus.lockstep import LockstepConfig, RunConfig

MODELS = ("linear", "gtm")


@dataclass(frozen=True)
class DamageEvent:
    case: int
    at_s: float
    clear_s: float | None = None


@dataclass(frozen=True)
class FaultEvent:
    """An actuator failure (2.1.16), sensor uncertainty (2.1.17) or wind from `at_s`, cleared at `clear_s`."""

    kind: str                 # "actuator" | "sensor" | "wind"
    target: str               # surface name (e.g. "ELLOB"), published channel (e.g. "theta_rad") or "air"
    fault: object             # plant_service.faults.ActuatorFault | SensorFault | Wind
    at_s: float
    clear_s: float | None = None


@dataclass(frozen=True)
class OperatingPointChange:
    """§11.4.2 case III: from at_s the flight moves to the trim at eas_kts, over ramp_s (the FCC's
    autothrottle target and the (x0, u0) of the FCC and the detector move linearly)."""

    at_s: float
    eas_kts: float
    ramp_s: float = 20.0


@dataclass(frozen=True)
class PlantConfig:
    """The aircraft model and everything scheduled on it. options: the model's [plant] table
    (plant_service.trim.build_model); seed: sensor noise and turbulence."""

    model: str
    period_s: float                                   # T [s]
    options: dict = dataclasses.field(default_factory=dict)
    seed: int = 0
    damage: tuple[DamageEvent, ...] = ()
    faults: tuple[FaultEvent, ...] = ()
    redundant_sensors: dict = dataclasses.field(default_factory=dict)   # channel -> vote weights
    sensor_noise: dict = dataclasses.field(default_factory=dict)        # channel -> σ (channel unit)
    operating_points: tuple[OperatingPointChange, ...] = ()


@dataclass(frozen=True)
class PlantNodeConfig:
    run: RunConfig
    lockstep: LockstepConfig
    plant: PlantConfig
