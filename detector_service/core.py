"""The damage detector of dissertation §11.3.2: two adaptive models and the decision rule (pure)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ftc_bus.ranges import Fraction, NonNegative, Positive
from detector_service import estimators
from detector_service.decision import DamageDecision, Decision, DecisionConfig
from detector_service.effectiveness import EffectivenessMonitor
from ftc_aircraft.operating_point import OperatingPoint

if TYPE_CHECKING:
    from detector_service.config import DetectorConfig

# Healthy structure (11.2.5): longitudinal states [u, w, q, θ] with the longitudinal inputs (elevator;
# throttle when the detector regresses on it), lateral-directional [v, r, p, φ, ψ] with the others
# (rudder; aileron) (indices in the dissertation's state order).
LONGITUDINAL_STATES, LATERAL_STATES = [0, 1, 2, 3], [4, 5, 6, 7, 8]
LONGITUDINAL_INPUTS = ("elevator_deg", "throttle_frac")
PHI_INDEX = 7   # the text plots the 8th residual component, Δφ (Figs 11.2, 11.5, ...)


@dataclass(frozen=True)
class DamageSettings:
    """[detector.damage]: the two adaptive models of §11.3.2 and the decision rule (decision.py)."""
    healthy_threshold: Positive      # η1 (on J1, or on the coupling CUSUM g when coupling_drift > 0)
    damaged_threshold: Positive      # η2 (on J2)
    window_s: Positive = 10.0
    persistence_s: Positive = 2.0
    settle_s: NonNegative = 20.0
    hysteresis: Fraction = 0.8
    am: NonNegative = 0.0
    mu: Positive = 1.0
    highpass_s: Positive = 10.0
    coupling_drift: NonNegative = 0.0  # ν > 0: damage from the coupling CUSUM, healthy_threshold on g (decision.py)
    disturbance_persistence_s: NonNegative = 0.0  # 0: persistence_s (decision.py)
    hold_s: NonNegative = 0.0  # coupling CUSUM: a declared damage held at least this long (decision.py)
    latch: bool = False  # a declared damage is never cleared; its evidence ending is reported (decision.py)

    def blocks(self, inputs: tuple[str, ...]) -> list[tuple[list[int], list[int]]]:
        """The healthy model's (states, inputs) blocks (11.2.5), inputs by their index in `inputs`."""
        longitudinal = [i for i, n in enumerate(inputs) if n in LONGITUDINAL_INPUTS]
        lateral = [i for i, n in enumerate(inputs) if n not in LONGITUDINAL_INPUTS]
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
    damage = config.damage
    return DecisionConfig(
        window_samples=config.samples(damage.window_s),
        persistence_samples=config.samples(damage.persistence_s),
        settle_samples=config.settle_samples(damage.settle_s),
        healthy_threshold=damage.healthy_threshold, damaged_threshold=damage.damaged_threshold,
        hysteresis=damage.hysteresis, coupling_drift=damage.coupling_drift,
        disturbance_persistence_samples=(config.samples(damage.disturbance_persistence_s)
                                         if damage.disturbance_persistence_s > 0 else 0),
        hold_samples=config.settle_samples(damage.hold_s), latch=damage.latch)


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
        damage = config.damage
        self.healthy = estimators.healthy_model(A, B, damage.blocks(config.inputs), self.state_scale,
                                                config.input_scale, damage.am, damage.mu)
        self.damaged = estimators.damaged_model(A, B, self.state_scale, config.input_scale, damage.am, damage.mu)
        n, m = B.shape
        self._condition = HighPass(damage.highpass_s, config.period_s, n + m)
        self.decision = DamageDecision(decision_config(config))
        self.effectiveness = (EffectivenessMonitor(tuple(config.inputs), B, config)
                              if config.effectiveness.ratio else None)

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
        self.started_now: list[tuple[int, int]] = []    # (change, samples inhibited) begun at the last `at`

    def at(self, t_s: float, decision: DamageDecision) -> tuple[np.ndarray, np.ndarray]:
        self.started_now = []
        if not self.schedule.changes:
            return self.x0, self.u0
        x0, trim, _airspeed = self.schedule.at(t_s)
        self.x0 = x0
        self.u0 = np.array([trim.get(n, u) for n, u in zip(self.cfg.inputs, self.u0)])
        for i, (start, end) in enumerate(self.schedule.ramp_ends()):
            if i not in self._started and t_s >= start:
                self._started.add(i)
                damage = self.cfg.damage
                samples = self.cfg.samples(end - start + max(damage.settle_s, damage.window_s))
                decision.inhibit(samples)
                self.started_now.append((i, samples))
        return self.x0, self.u0
