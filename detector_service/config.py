"""What the detector service runs on (typed, checked by ftc_stack.scenario when a scenario is read)."""

from __future__ import annotations

from dataclasses import dataclass

from detector_service.core import DetectorConfig
from ftc_bus.lockstep import RunConfig


@dataclass(frozen=True)
class DetectorNodeConfig:
    run: RunConfig
    detector: DetectorConfig
