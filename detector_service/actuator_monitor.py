"""Actuator-failure detection and isolation: one detector per failure pattern (figure 2.2), pure.

The failure model (2.1.16): surface i flies u_i = (1 − σ_i) v_i + σ_i ū_i, v_i the command, σ_i = 1
once it has failed. Every servo of ftc_bus.messages.MONITORED_SERVOS reports its own position z_i
(a surface position sensor, 15 ms old like every sensor). The monitor predicts z_i with a bank of
models, each a copy of the nominal servo and sensor-delay model (ftc_aircraft.servos: 5 Hz,
300 °/s, position limits), driven by the FCC's commands:

    healthy    σ_i = 0: the servo follows v_i                      residual r_i = z_i − ẑ_i
    lock       σ_i = 1, ū_i = z_i at the trip (lock in place, (5.1.2))
    hard-over  σ_i = 1, runaway at the rate limit to the upper / the lower stop (two models)
    float      σ_i = 1, servo input lost: faired to 0 (how the plant models a floating surface)

Decision per servo. Trip statistic: the mean of r_i over the last second, |r̄_i| (a mismatch of
the servo model, e.g. the loop delays ±25 %, gives a residual up to 0.9° on a fast-moving aileron but
zero-mean: its 1 s mean stayed below 0.02° over 120 s of noisy turbulent flight, while a stuck
surface gives a residual of one sign). HEALTHY → SUSPECT when |r̄_i| > threshold (the pattern
models are then started from the measured position); after `persistence` samples, FAILED if
|r̄_i| is still above the threshold, with the pattern whose model's RMS residual over the second half
of them is smallest (the first half lets the started models catch up: the measured position is 15 ms
old, a runaway moves 4.5° in that time; ties go to the first of hard-over up, hard-over down, float,
lock: a surface locked at a stop or at 0 is indistinguishable from a hard-over or a float, and is
called that), or UNISOLATED when none fits within pattern_tolerance. Confidence = 1 − RMS(best
pattern) / RMS(healthy) over that half. Onset: for a lock, the first sample of the run of positions
within onset_floor of the locked one (the residual only grows once the command has moved away, which
can take many seconds); otherwise the sample after the last one with |r_i| ≤ onset_floor.
FAILED → HEALTHY (cleared) once |r̄_i| has stayed below hysteresis × threshold for `clear` samples
and, within them, the isolated pattern's model has been off by more than pattern_tolerance (the
data contradict the failure: a locked surface whose command passes slowly through the lock
position is not cleared). Each servo has its own bank entry: the bank grows linearly with the
servos, and simultaneous failures of several servos are isolated separately.

What it cannot see: a failure while the command does not move (a lock at the commanded position
only shows once the command moves away by more than the threshold), and a loss of effectiveness,
which moves the surface as commanded (§5.2.1 treats it as damage: the chapter-11 detector's job).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from ftc_bus.ranges import Positive
from detector_service.sampling import samples
from ftc_aircraft import servos
from ftc_aircraft.operating_point import OperatingPoint
from ftc_aircraft.servos import SERVO_SURFACES, grouped_controls
from ftc_bus.messages import MONITORED_SERVOS

GROUPED_SURFACES = ("elevator_deg", "aileron_deg", "rudder_deg")    # the FCC's surface commands
SERVO_STEP_S = 0.005                # the servo model's integration step (the plant's realistic one)
_MONITORED = np.array([SERVO_SURFACES.index(s) for s in MONITORED_SERVOS])
_SERVO_MAP = np.array([[grouped_controls(*np.eye(3)[j]).get(name, 0.0) for j in range(3)]
                       for name in SERVO_SURFACES])     # servo command per grouped command


class Pattern(Enum):
    HARD_OVER = "hard-over"
    FLOAT = "float"
    LOCK_IN_PLACE = "locked"
    UNISOLATED = "unisolated"


# the hypothesis models, in tie-break order: (pattern, the (2.1.16) failure mode applied, its value)
HYPOTHESES = ((Pattern.HARD_OVER, "hard_over", 1.0), (Pattern.HARD_OVER, "hard_over", -1.0),
              (Pattern.FLOAT, "float", 0.0), (Pattern.LOCK_IN_PLACE, "lock", 0.0))


@dataclass(frozen=True)
class ActuatorSettings:
    """[detector.actuators]: the monitor's settings (it is on whenever the plant reports each servo's position)."""
    threshold_deg: Positive = 0.15      # on the mean_s mean of each servo's healthy residual
    persistence_s: Positive = 0.3
    clear_s: Positive = 2.0
    mean_s: Positive = 1.0                 # the trip statistic's window
    pattern_tolerance_deg: Positive = 0.5  # RMS residual within which a pattern model explains the data

    def in_samples(self, period_s: float) -> "MonitorConfig":
        return MonitorConfig(self.threshold_deg, samples(self.persistence_s, period_s), samples(self.clear_s, period_s),
                             samples(self.mean_s, period_s), self.pattern_tolerance_deg)


@dataclass(frozen=True)
class MonitorConfig:
    """ActuatorSettings in samples, with the monitor's fixed constants."""
    threshold_deg: float
    persistence_samples: int
    clear_samples: int
    mean_samples: int
    pattern_tolerance_deg: float
    onset_floor_deg: float = 0.02
    hysteresis: float = 0.5
    history_samples: int = 4000         # positions kept for the lock onset estimate

    def __post_init__(self):
        if not (self.threshold_deg > 0 and 0 <= self.onset_floor_deg < self.threshold_deg
                and self.pattern_tolerance_deg > 0 and 0 < self.hysteresis <= 1
                and min(self.persistence_samples, self.clear_samples, self.mean_samples) >= 1):
            raise ValueError(f"actuator monitor: need threshold > onset floor >= 0, pattern tolerance > 0, "
                             f"0 < hysteresis <= 1, persistence, clear and mean windows >= 1 sample; got {self}")


@dataclass(frozen=True)
class ActuatorEvent:
    servo: str
    component: int                  # 1 + index in MONITORED_SERVOS
    failed: bool                    # False: cleared
    pattern: Pattern | None
    position_deg: float             # measured position at the decision
    sample: int                     # decision sample k (the state sample z was measured at)
    onset_sample: int
    confidence: float
    residual_mean_deg: float        # |r̄|, the trip statistic, at the decision
    threshold_deg: float


def servo_commands(elevator_deg: float, aileron_deg: float, rudder_deg: float) -> np.ndarray:
    """The grouped commands as one command per servo (SERVO_SURFACES order), as the plant maps them
    (grouped_controls: each servo takes one grouped command, or its negative, or nothing)."""
    return _SERVO_MAP @ np.array([elevator_deg, aileron_deg, rudder_deg], dtype=float)


def monitor_for(op: OperatingPoint, cfg) -> "ActuatorMonitor | None":
    """The monitor of the operating point's aircraft (None for a model without servos): its nominal
    servo and delay model (op.servos: nominal delays whatever the plant flies), stepped every 5 ms,
    or ideal servos as the plant has them, at rest at the operating point's trim. cfg: the
    detector's configuration (detector_service.config.DetectorConfig). ValueError for a
    configuration the servo model cannot run."""
    if op.servos is None:
        return None
    trim_surfaces_deg = op.input_columns(GROUPED_SURFACES)[1]
    step_s = op.period_s if op.servos.ideal else SERVO_STEP_S
    substeps = op.period_s / step_s
    if abs(substeps - round(substeps)) > 1e-9:
        raise ValueError(f"actuator monitor: the servo model's 5 ms step must divide the period {op.period_s} s")
    spec = servos.spec(op.servos, step_s)
    return ActuatorMonitor(spec, int(round(substeps)), servo_commands(*trim_surfaces_deg),
                           cfg.actuators.in_samples(cfg.period_s))


class _ServoBank:
    """Copies of the servos plus the sensor delay line, each with its own failure (row 0 healthy,
    then HYPOTHESES), stepped `substeps` times per sample as the plant steps them: the plant's own
    compiled servo step (ftc_aircraft.servos.servo_models), on the monitor's nominal spec."""

    def __init__(self, spec: servos.ActuatorSpec, substeps: int, command: np.ndarray):
        self.substeps = substeps
        self.layout = servos.BankLayout(spec.command_delay_steps, spec.output_delay_steps, spec.sensor_delay_steps)
        self.actuator = spec.rows
        models = 1 + len(HYPOTHESES)
        self.fail_mode = np.zeros((models, servos.N_SERVOS), dtype=np.int64)
        self.fail_value = np.zeros((models, servos.N_SERVOS))
        for m, (_pattern, mode, value) in enumerate(HYPOTHESES, start=1):
            self.fail_mode[m, _MONITORED] = servos.FAILURE_CODES[mode]
            self.fail_value[m, _MONITORED] = value
        y = np.clip(np.asarray(command, dtype=float), spec.lower, spec.upper)     # at rest at the command
        lay = self.layout
        self.states = np.tile(y, (models, lay.size // servos.N_SERVOS))    # positions and every delay line
        self._sensed_positions = [lay.sensed + row * servos.N_SERVOS for row in range(spec.sensor_delay_steps + 1)]

    def step(self, command: np.ndarray, models: int) -> np.ndarray:
        """The first `models` copies one sample on under the servo commands held over it; returns
        their sensed positions of the monitored servos, one row per copy."""
        sensed = servos.servo_models(self.states[:models], self.layout.dims, np.ascontiguousarray(command, dtype=float),
                                          self.actuator, self.fail_mode, self.fail_value, self.substeps)
        return sensed[:, _MONITORED]

    def restart_patterns(self, i: int, position_deg: float) -> None:
        """Monitored servo i starts again from the measured position in every pattern model."""
        j = _MONITORED[i]
        self.states[1:, j] = position_deg
        for at in self._sensed_positions:
            self.states[1:, at + j] = position_deg


class _Window:
    """The last `length` rows appended, oldest first, as one contiguous array: each row is written
    twice, at i and i + length, so the window is always the slice [next, next + length)."""

    def __init__(self, length: int, width: int):
        self.rows = np.zeros((2 * length, width))
        self.length, self.next, self.count = length, 0, 0

    def append(self, row: np.ndarray) -> np.ndarray:
        """Append a row; returns the window (a view, valid until the next append)."""
        self.rows[self.next] = self.rows[self.next + self.length] = row
        self.next = (self.next + 1) % self.length
        self.count = min(self.count + 1, self.length)
        return self.rows[:self.count] if self.count < self.length else self.rows[self.next:self.next + self.length]


@dataclass
class _Servo:
    status: str = "healthy"          # healthy | suspect | failed
    quiet_sample: int = 0            # last sample with |r| <= onset floor
    onset_sample: int = 0
    count: int = 0
    pattern_index: int | None = None # failed: the hypothesis isolated (None: unisolated)
    sum_sq_healthy: float = 0.0      # over the second half of the decision window
    sum_sq_patterns: np.ndarray = field(default_factory=lambda: np.zeros(0))
    calm: int = 0                    # consecutive samples with |r̄| below hysteresis × threshold (failed)
    contradicted: bool = False       # within them, the isolated pattern's model was off by > tolerance


class ActuatorMonitor:
    def __init__(self, spec: servos.ActuatorSpec, substeps: int, trim_command: np.ndarray, config: MonitorConfig):
        """trim_command: the servo commands at trim (servo_commands of the trim surfaces)."""
        self.cfg = config
        self.trim_command = np.asarray(trim_command, dtype=float)
        self.models = _ServoBank(spec, substeps, self.trim_command)
        self.servos = [_Servo() for _ in MONITORED_SERVOS]
        self.k = 0
        self.history: deque = deque(maxlen=config.history_samples)    # measured positions, newest last
        self._recent = _Window(config.mean_samples, len(MONITORED_SERVOS))   # healthy residuals
        self.residual_deg = np.zeros(len(MONITORED_SERVOS))   # healthy model's residual at the last report
        self.residual_mean_deg = np.zeros(len(MONITORED_SERVOS))   # r̄, its mean over the last mean_samples
        self.max_healthy_mean_deg = 0.0      # largest |r̄| while every servo was healthy (the nominal floor)
        self.rejected = 0                    # position reports of the wrong size or not finite

    def step(self, command: np.ndarray, measured_deg) -> list[ActuatorEvent]:
        """command: servo commands held over [kT, (k+1)T); measured_deg: the positions reported at
        (k+1)T (MONITORED_SERVOS order), or None for a sample whose report was lost or unusable
        (the models move on, nothing is decided). Returns the decisions taken at this sample."""
        z = None if measured_deg is None else np.asarray(measured_deg, dtype=float)
        if z is not None and (z.shape != (len(MONITORED_SERVOS),) or not np.all(np.isfinite(z))):
            z = None
            self.rejected += 1
        self.k += 1
        watching = any(s.status != "healthy" for s in self.servos)
        predicted, *predicted_patterns = self.models.step(command, 1 + len(HYPOTHESES) if watching else 1)
        if z is None:
            return []
        self.history.append(z)
        r = self.residual_deg = z - predicted
        self.residual_mean_deg = self._recent.append(r).mean(axis=0)
        pattern_r = [z - p for p in predicted_patterns]           # [] unless watching
        cfg, events = self.cfg, []
        if not watching:
            self.max_healthy_mean_deg = max(self.max_healthy_mean_deg, float(np.abs(self.residual_mean_deg).max()))
        for i, servo in enumerate(self.servos):
            mean = abs(self.residual_mean_deg[i])
            if servo.status == "healthy":
                if abs(r[i]) <= cfg.onset_floor_deg:
                    servo.quiet_sample = self.k
                elif mean > cfg.threshold_deg:
                    self._trip(i, servo, z[i])
            elif servo.status == "suspect":
                servo.count += 1
                if servo.count > cfg.persistence_samples // 2:
                    servo.sum_sq_healthy += r[i] ** 2
                    servo.sum_sq_patterns += np.array([p[i] ** 2 for p in pattern_r])
                if servo.count >= cfg.persistence_samples:
                    events += self._decide(i, servo, z[i])
            else:
                if mean < cfg.hysteresis * cfg.threshold_deg:
                    servo.calm += 1
                    j = servo.pattern_index
                    servo.contradicted |= j is None or abs(pattern_r[j][i]) > cfg.pattern_tolerance_deg
                else:
                    servo.calm, servo.contradicted = 0, False
                if servo.calm >= cfg.clear_samples and servo.contradicted:
                    servo.status, servo.quiet_sample = "healthy", self.k
                    events.append(ActuatorEvent(MONITORED_SERVOS[i], i + 1, False, None, float(z[i]), self.k,
                                                servo.onset_sample, 0.0, mean, cfg.threshold_deg))
        return events

    def _trip(self, i: int, servo: _Servo, position_deg: float) -> None:
        servo.status, servo.onset_sample = "suspect", servo.quiet_sample + 1
        servo.count, servo.sum_sq_healthy = 0, 0.0
        servo.sum_sq_patterns = np.zeros(len(HYPOTHESES))
        self.models.restart_patterns(i, position_deg)

    def _decide(self, i: int, servo: _Servo, position_deg: float) -> list[ActuatorEvent]:
        mean = abs(float(self.residual_mean_deg[i]))
        if mean <= self.cfg.threshold_deg:                  # a transient, not a failure
            servo.status = "healthy"
            return []
        n = servo.count - self.cfg.persistence_samples // 2
        rms_healthy = np.sqrt(servo.sum_sq_healthy / n)
        rms = np.sqrt(servo.sum_sq_patterns / n)
        best = int(np.argmin(rms))                          # first minimum: the tie-break order
        pattern = HYPOTHESES[best][0] if rms[best] <= self.cfg.pattern_tolerance_deg else Pattern.UNISOLATED
        if pattern is Pattern.LOCK_IN_PLACE:
            servo.onset_sample = self.k - self._constant_run(i) + 1
        servo.status, servo.calm, servo.contradicted = "failed", 0, False
        servo.pattern_index = best if pattern is not Pattern.UNISOLATED else None
        confidence = float(max(0.0, 1.0 - rms[best] / rms_healthy)) if rms_healthy > 0 else 0.0
        return [ActuatorEvent(MONITORED_SERVOS[i], i + 1, True, pattern, float(position_deg), self.k,
                              servo.onset_sample, confidence, mean, self.cfg.threshold_deg)]

    def _constant_run(self, i: int) -> int:
        """How many of the newest positions of servo i lie within onset_floor of the newest."""
        newest, run = self.history[-1][i], 0
        for z in reversed(self.history):
            if abs(z[i] - newest) > self.cfg.onset_floor_deg:
                break
            run += 1
        return run
