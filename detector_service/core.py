"""The damage detector of dissertation §11.3.2: two adaptive models and the decision rule (pure)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from detector_service import estimators
from detector_service.decision import DamageDecision, Decision, DecisionConfig
from detector_service.effectiveness import EffectivenessMonitor
from ftc_aircraft.operating_point import OperatingPoint

# Healthy structure (11.2.5): longitudinal states [u, w, q, θ] with the longitudinal inputs (elevator;
# throttle when the detector regresses on it), lateral-directional [v, r, p, φ, ψ] with the others
# (rudder; aileron) (indices in the dissertation's state order).
LONGITUDINAL_STATES, LATERAL_STATES = [0, 1, 2, 3], [4, 5, 6, 7, 8]
LONGITUDINAL_INPUTS = ("elevator_deg", "throttle_frac")
PHI_INDEX = 7   # the text plots the 8th residual component, Δφ (Figs 11.2, 11.5, ...)


@dataclass
class DetectorConfig:
    period_s: float
    healthy_threshold: float
    damaged_threshold: float
    window_s: float = 10.0
    persistence_s: float = 2.0
    settle_s: float = 20.0
    hysteresis: float = 0.8
    am: float = 0.0
    mu: float = 1.0
    highpass_s: float = 10.0
    coupling_drift: float = 0.0      # ν > 0: damage from the coupling CUSUM, healthy_threshold on g (decision.py)
    disturbance_persistence_s: float = 0.0   # 0: persistence_s (decision.py)
    damage_hold_s: float = 0.0       # coupling CUSUM: a declared damage held at least this long (decision.py)
    damage_latch: bool = False       # a declared damage is never cleared; its evidence ending is reported (decision.py)
    # nominal amplitudes (RMS of the high-passed signals in healthy flight of the shipped scenario):
    # residual scaling S and regressor scaling Γ = μ / scale²
    state_scale: tuple[float, ...] = (10.0, 0.7, 0.008, 0.03, 1.1, 0.014, 0.09, 0.08, 0.085)
    input_scale: tuple[float, ...] = (0.37, 0.65)
    # the inputs regressed on, as measured by the surface position sensors (§11.1 manipulates the
    # elevator and the rudder; a loop that also drives aileron and throttle needs them here)
    inputs: tuple[str, ...] = ("elevator_deg", "rudder_deg")
    # actuator-failure monitor (detector_service/actuator_monitor.py), on whenever the plant reports
    # each servo's position
    actuator_threshold_deg: float = 0.15          # on the 1 s mean of each servo's residual
    actuator_persistence_s: float = 0.3
    actuator_clear_s: float = 2.0
    actuator_mean_s: float = 1.0
    actuator_pattern_tolerance_deg: float = 0.5
    # chapter-12 sensor-bias bank (detector_service/sensor_bank.py), off without sensor_channels: the
    # candidate sensors (STATE_ORDER names) and the frequency of each one's known bias signal
    # (rad/s; 0: a constant bias)
    sensor_channels: tuple[str, ...] = ()
    sensor_states: tuple[str, ...] = ()      # the block the bank models (default every state)
    sensor_inputs: tuple[str, ...] = ()      # and its inputs (default the detector's)
    sensor_signal_radps: tuple[float, ...] = ()
    sensor_max_faulty: int = 2
    sensor_window_s: float = 10.0
    sensor_smoothing_s: float = 0.0
    sensor_threshold: float = 1e-3
    sensor_fit_ratio: float = 2.0
    sensor_fit_floor: float = 0.0
    sensor_persistence_s: float = 1.0
    sensor_settle_s: float = 50.0
    sensor_forgetting: float = 0.999     # normalised least squares; 1: no forgetting, 0: the gradient law
    sensor_mu: float = 1.0
    sensor_bias_gain: float = 0.01
    # kinematic sensor bank (detector_service/kinematic_bank.py): off with a window of 0; one
    # threshold per kinematic_bank.PATTERNS entry (`ftc calibrate`; () = all 1, uncalibrated)
    kinematic_window_s: float = 0.0
    # control-effectiveness loss (detector_service/effectiveness.py): off with (); a surface whose
    # least-squares effectiveness on its own axis stays below its fraction of baseline × nominal
    effectiveness_ratio: tuple[float, ...] = ()        # one per effectiveness_inputs
    effectiveness_clear_ratio: float = 0.8
    effectiveness_window_s: float = 45.0
    effectiveness_persistence_s: float = 3.0
    effectiveness_inputs: tuple[str, ...] = ("elevator_deg", "rudder_deg")
    effectiveness_baseline: tuple[float, ...] = ()     # b̂ / b_nominal in nominal flight (`ftc calibrate`); (): 1
    # output-sensor check of §12.2.2.2 (detector_service/output_sensor.py): off without a channel;
    # output_sensor_order: the plant's order from output_sensor_inputs (default the detector's) to it
    output_sensor_channel: str = ""
    output_sensor_inputs: tuple[str, ...] = ()
    output_sensor_order: int = 0
    output_sensor_signal_radps: float = 0.0       # the known bias signal: sin(ω t), 0: a constant
    output_sensor_filter_s: float = 1.0           # τΛ of Λ(z) = (z − exp(−T/τΛ))^n
    output_sensor_window_s: float = 10.0
    output_sensor_threshold: float = 1e-4
    output_sensor_min_confidence: float = 0.5
    output_sensor_persistence_s: float = 12.0     # longer than the window (output_sensor.py)
    output_sensor_settle_s: float = 20.0
    kinematic_thresholds: tuple[float, ...] = ()
    kinematic_persistence_s: float = 2.0
    kinematic_isolation_confidence: float = 0.0   # below it a certain fault is raised UNISOLATED (kinematic_bank.py)

    def samples(self, seconds: float) -> int:
        return max(1, int(round(seconds / self.period_s)))

    def blocks(self) -> list[tuple[list[int], list[int]]]:
        """The healthy model's (states, inputs) blocks (11.2.5), inputs by their index in `inputs`."""
        longitudinal = [i for i, n in enumerate(self.inputs) if n in LONGITUDINAL_INPUTS]
        lateral = [i for i, n in enumerate(self.inputs) if n not in LONGITUDINAL_INPUTS]
        return [(LONGITUDINAL_STATES, longitudinal), (LATERAL_STATES, lateral)]


@dataclass
class DetectorOutput:
    healthy_residual: np.ndarray
    damaged_residual: np.ndarray
    decision: Decision
    effectiveness: list = dataclasses.field(default_factory=list)   # (surface, lost?, fraction, onset sample) changes


class HighPass:
    """First-order high-pass y = τs/(τs + 1)[x], sampled: y(k) = α (y(k−1) + x(k) − x(k−1)), α = τ/(τ + T).

    Applied identically to every state and input, it keeps the linear relation
    x(k+1) = A x(k) + B u(k) + f0 (it commutes with the shift) while removing the constant offset
    and the new trim that damage brings, which otherwise dominate the regressor and stall the
    gradient laws (docs/theory.md, F3: "m² jumps ~250×"). The offset term f̂0 then estimates ≈ 0.
    """

    def __init__(self, tau_s: float, period_s: float, size: int):
        if not tau_s > 0:
            raise ValueError(f"high-pass time constant must be > 0 s, got {tau_s}")
        self.alpha = tau_s / (tau_s + period_s)
        self.y = np.zeros(size)
        self.x_prev = np.zeros(size)     # at rest before the start: perturbations were zero

    def step(self, x: np.ndarray) -> np.ndarray:
        self.y = self.alpha * (self.y + x - self.x_prev)
        self.x_prev = np.array(x, dtype=float)
        return self.y.copy()


def decision_config(config: DetectorConfig) -> DecisionConfig:
    """The decision layer's settings (decision.py) in samples."""
    return DecisionConfig(
        window_samples=config.samples(config.window_s),
        persistence_samples=config.samples(config.persistence_s),
        settle_samples=int(round(config.settle_s / config.period_s)),
        healthy_threshold=config.healthy_threshold, damaged_threshold=config.damaged_threshold,
        hysteresis=config.hysteresis, coupling_drift=config.coupling_drift,
        disturbance_persistence_samples=(config.samples(config.disturbance_persistence_s)
                                         if config.disturbance_persistence_s > 0 else 0),
        hold_samples=int(round(config.damage_hold_s / config.period_s)), latch=config.damage_latch)


class DamageDetector:
    def __init__(self, op: OperatingPoint, config: DetectorConfig):
        """op: the operating point (A, and the columns of B for config.inputs); ValueError for a
        configuration that does not fit it."""
        A = op.A.copy()
        B, self.u0 = op.input_columns(config.inputs)
        self.cfg = config
        self.state_scale = np.asarray(config.state_scale, dtype=float)
        if self.state_scale.shape != (A.shape[0],) or np.any(self.state_scale <= 0):
            raise ValueError(f"state_scale needs {A.shape[0]} positive values, got {config.state_scale}")
        if len(config.input_scale) != B.shape[1] or min(config.input_scale) <= 0:
            raise ValueError(f"input_scale needs {B.shape[1]} positive values (one per input of "
                             f"{list(config.inputs)}), got {config.input_scale}")
        self.healthy = estimators.healthy_model(A, B, config.blocks(), self.state_scale,
                                                config.input_scale, config.am, config.mu)
        self.damaged = estimators.damaged_model(A, B, self.state_scale, config.input_scale, config.am, config.mu)
        n, m = B.shape
        self._condition = HighPass(config.highpass_s, config.period_s, n + m)
        self.decision = DamageDecision(decision_config(config))
        self.effectiveness = (EffectivenessMonitor(tuple(config.inputs), B, config)
                              if config.effectiveness_ratio else None)

    def step(self, dx: np.ndarray, du: np.ndarray) -> DetectorOutput:
        """Δx(k) and the Δu(k) that answers it."""
        n = len(dx)
        filtered = self._condition.step(np.concatenate([dx, du]))
        dx_f, du_f = filtered[:n], filtered[n:]
        em1 = self.healthy.step(dx_f, du_f)
        em2 = self.damaged.step(dx_f, du_f)
        decision = self.decision.step(em1 / self.state_scale, em2 / self.state_scale)
        effectiveness = self.effectiveness.step(dx, du) if self.effectiveness is not None else []
        return DetectorOutput(em1, em2, decision, effectiveness)

    def identified_damaged_model(self):
        """(Â(2), B̂(2), f̂0(2)) of the fully coupled detector (Prop. 11.3.3)."""
        return self.damaged.blocks[0].model()


class TrimFollower:
    """The detector's (x0, u0) under a scheduled operating-point change (ftc_aircraft.
    operating_point.OperatingSchedule, §11.4.2 case III): perturbations about the moving trim, and no damage decision
    from the start of each ramp until it has settled (ramp + the longer of the settling time and the
    window, so that no window still holds the ramp's transient)."""

    def __init__(self, schedule, cfg: DetectorConfig, x0: np.ndarray, u0: np.ndarray):
        self.schedule, self.cfg = schedule, cfg
        self.x0, self.u0 = np.asarray(x0, dtype=float), np.asarray(u0, dtype=float)
        self._started: set[int] = set()

    def at(self, t_s: float, decision: DamageDecision) -> tuple[np.ndarray, np.ndarray]:
        if not self.schedule.changes:
            return self.x0, self.u0
        x0, trim, _airspeed = self.schedule.at(t_s)
        self.x0 = x0
        self.u0 = np.array([trim.get(n, u) for n, u in zip(self.cfg.inputs, self.u0)])
        for i, (start, end) in enumerate(self.schedule.ramp_ends()):
            if i not in self._started and t_s >= start:
                self._started.add(i)
                decision.inhibit(self.cfg.samples(end - start + max(self.cfg.settle_s, self.cfg.window_s)))
        return self.x0, self.u0
