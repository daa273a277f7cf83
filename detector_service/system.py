"""Every detector on one operating point, assembled once (pure): what the detector node, the offline
loop and the calibration run.

    damage        the damage detector of §11.3.2 and the control-effectiveness monitor (core.py)
    sensor_bank   the chapter-12 sensor-bias bank (sensor_bank.py), None without sensor_channels
    output_check  the output-sensor check of §12.2.2.2 (output_sensor.py), None without a channel
    kinematic     the kinematic sensor bank (kinematic_bank.py), None without a window
    actuators     the actuator-failure monitor (actuator_monitor.py), None on a model without servos
    front         the damage front (hypothesis_bank.py), None without its calibration or damage models
    trim          where (x0, u0) are under a scheduled operating-point change (core.TrimFollower)

Three inputs, three steps, because each detector needs its own pairing of the samples:
`step(t_s, x, u, wind)` with x(k), the surfaces held after it (reported with x(k+1)) and the air
data's body wind over that interval (the front's), `step_kinematic`
with each state as it comes (no command needed) and `step_actuators` with the servo positions of
x(k+1) and the FCC's command that answered x(k).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from detector_service.actuator_monitor import ActuatorEvent, monitor_for
from detector_service.config import DetectorConfig
from detector_service.core import DamageDetector, DetectorOutput, TrimFollower
from detector_service.hypothesis_bank import FrontDecision, front_for, hypotheses
from detector_service.kinematic_bank import KinematicDecision, kinematic_bank_for
from detector_service.output_sensor import OutputSensorDecision, output_check_for
from detector_service.sensor_bank import SensorDecision, bank_for
from ftc_aircraft.operating_point import OperatingPoint, OperatingSchedule


@dataclass
class SampleOutput:
    damage: DetectorOutput                     # residuals, the damage decision, effectiveness changes
    sensor: SensorDecision | None              # the sensor-bias bank's decision (None: no bank)
    output: OutputSensorDecision | None        # the output-sensor check's (None: no check)
    front: FrontDecision | None                # the damage front's (None: no front)
    dx: np.ndarray                             # x(k) − x0 and u − u0, the perturbations judged
    du: np.ndarray


class DetectorSystem:
    def __init__(self, op: OperatingPoint, cfg: DetectorConfig):
        """ValueError names a configuration that does not fit the operating point."""
        self.cfg = cfg
        self.damage = DamageDetector(op, cfg)
        self.sensor_bank = bank_for(cfg, op)
        self.output_check = output_check_for(cfg)
        self.kinematic = kinematic_bank_for(cfg)
        self.actuators = monitor_for(op, cfg)
        self.front = front_for(op, cfg.front, tuple(cfg.inputs), cfg.period_s)
        self.trim = TrimFollower(OperatingSchedule(op), cfg, op.x0, self.damage.u0)
        self._op = op

    def step(self, t_s: float, x: np.ndarray, u: np.ndarray, wind_ftps: np.ndarray | None = None) -> SampleOutput:
        """x(k) (absolute, STATE_ORDER) at t_s = kT, the detector inputs held over [kT, (k+1)T) and
        the body wind over it [ft/s] (ftc_aircraft.air_data.interval_wind_ftps: the front's)."""
        x0, u0 = self.trim.at(t_s, self.damage.decision)
        if self.front is not None:
            for change, samples in self.trim.started_now:
                self._retarget_front(self.front, self._op.schedule[change], samples)
        dx, du = x - x0, u - u0
        out = self.damage.step(dx, du)
        front = self.front.step(dx, du, wind_ftps) if self.front is not None else None
        sensor = self.sensor_bank.step(dx, du) if self.sensor_bank is not None else None
        output = None
        if self.output_check is not None:
            check, channel, columns = self.output_check
            output = check.step(dx[channel], du[list(columns)])
        return SampleOutput(out, sensor, output, front, dx, du)

    def _retarget_front(self, front, change, samples: int) -> None:
        """A scheduled change begins: the front tests the models of its trim once it has settled
        (the old ones where the operating-point file has none for it), with σ and h_c at its
        airspeed when the calibration is speed-scheduled."""
        if change.A is not None and change.B_by_input is not None and change.damage_models:
            models = hypotheses(self._op, tuple(self.cfg.inputs), change.A, change.B_by_input, change.f0,
                                change.damage_models, self.cfg.front.air_data)
        else:
            models = front.models
        schedule = self.cfg.front.schedule
        front.retarget(models, samples, self.cfg.front.at_speed(change.eas_kts) if schedule else None)

    def step_kinematic(self, x: np.ndarray, lost: int = 0,
                       position_ned_ft: tuple[float, float, float] | None = None) -> KinematicDecision | None:
        """A state as it comes (lost: the samples missed just before it); None without the bank."""
        return self.kinematic.step(x, lost, position_ned_ft) if self.kinematic is not None else None

    def step_actuators(self, servo_command: np.ndarray, positions) -> list[ActuatorEvent]:
        """The positions reported at (k+1)T (None: not reported) against the servo commands that
        answered x(k); [] on a model without servos."""
        return self.actuators.step(servo_command, positions) if self.actuators is not None else []
