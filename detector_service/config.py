"""What the detector service runs on (typed, checked by ftc_stack.scenario when a scenario is read).

A scenario's [detector] table is DetectorConfig: the inputs and scales every detector shares, then
one sub-table per detector, each the settings class of its module (every default lives there once):

    [detector.damage]         core.DamageSettings             §11.3.2's two models and decision rule
    [detector.actuators]      actuator_monitor.ActuatorSettings   the actuator-failure monitor
    [detector.sensor_bank]    sensor_bank.SensorBankSettings      chapter 12's sensor-bias bank
    [detector.output_sensor]  output_sensor.OutputSensorSettings  §12.2.2.2's output-sensor check
    [detector.kinematic]      kinematic_bank.KinematicSettings    the kinematic sensor bank
    [detector.effectiveness]  effectiveness.EffectivenessSettings the control-effectiveness monitor
    [detector.front]          hypothesis_bank.FrontSettings       the damage front (one model per damage case)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from detector_service import sampling
from detector_service.actuator_monitor import ActuatorSettings
from detector_service.core import DamageSettings
from detector_service.effectiveness import EffectivenessSettings
from detector_service.hypothesis_bank import FrontSettings
from detector_service.kinematic_bank import KinematicSettings
from detector_service.output_sensor import OutputSensorSettings
from detector_service.sensor_bank import SensorBankSettings
from ftc_bus.lockstep import RunConfig


@dataclass(frozen=True)
class DetectorConfig:
    period_s: float                  # the scenario's sample period (set by the scenario, not the table)
    damage: DamageSettings
    # the inputs regressed on, as measured by the surface position sensors (§11.1 manipulates the
    # elevator and the rudder; a loop that also drives aileron and throttle needs them here)
    inputs: tuple[str, ...] = ("elevator_deg", "rudder_deg")
    # nominal amplitudes (RMS of the high-passed signals in healthy flight of the shipped scenario):
    # residual scaling S and regressor scaling Γ = μ / scale², shared by every detector
    state_scale: tuple[float, ...] = (10.0, 0.7, 0.008, 0.03, 1.1, 0.014, 0.09, 0.08, 0.085)
    input_scale: tuple[float, ...] = (0.37, 0.65)
    actuators: ActuatorSettings = ActuatorSettings()
    sensor_bank: SensorBankSettings = SensorBankSettings()
    output_sensor: OutputSensorSettings = OutputSensorSettings()
    kinematic: KinematicSettings = KinematicSettings()
    effectiveness: EffectivenessSettings = EffectivenessSettings()
    front: FrontSettings = FrontSettings()

    def samples(self, seconds: float) -> int:
        return sampling.samples(seconds, self.period_s)

    def settle_samples(self, seconds: float) -> int:
        return sampling.settle_samples(seconds, self.period_s)

    def with_settings(self, **tables) -> "DetectorConfig":
        """A copy with fields of the sub-tables replaced: with_settings(damage={"healthy_threshold": 2.0})."""
        return dataclasses.replace(self, **{name: dataclasses.replace(getattr(self, name), **values)
                                            for name, values in tables.items()})


@dataclass(frozen=True)
class DetectorNodeConfig:
    run: RunConfig
    detector: DetectorConfig
