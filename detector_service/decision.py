"""From "the residual converges to zero or not" (§11.3.2.3) to decisions with known behaviour.

Statistic: the windowed RMS of the scaled residual of each detector,
    J(k) = sqrt( (1/W) Σ_{j=k−W+1..k} ‖S em(j)‖² ),   S = diag(1 / nominal amplitude of each state),
over a window of W samples. Thresholds η1, η2 come from healthy flight: margin × the largest J
seen after the settling time (`ftc calibrate`, ftc_stack/calibration.py). The §11.3.2.3 rules, each held for a
persistence time before it is declared:
    J1 ≤ η1 and J2 ≤ η2            → healthy
    J1 > η1 and J2 ≤ η2            → damaged (the coupled model explains the data, the healthy one not)
    J2 > η2                        → disturbance (neither model explains the data: no damage decision)
Hysteresis: a declared state is left only when the statistics return below hysteresis × η.
A declared damage is latched against the disturbance rule (see `_raw`).
Onset: the first sample, after the last quiet interval, at which ‖S em1‖ exceeded η1.
Decisions are inhibited during the settling time after start (parameters converging).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from enum import IntEnum

import numpy as np


class Status(IntEnum):
    HEALTHY = 0
    DAMAGED = 1
    DISTURBANCE = 2


@dataclass
class DecisionConfig:
    window_samples: int
    persistence_samples: int
    settle_samples: int
    healthy_threshold: float        # η1
    damaged_threshold: float        # η2
    hysteresis: float = 0.8
    quiet_samples: int = 50         # consecutive quiet samples that end an excursion (onset estimate)

    def validate(self) -> "DecisionConfig":
        for name in ("window_samples", "persistence_samples", "quiet_samples"):
            if getattr(self, name) < 1:
                raise ValueError(f"decision {name} must be >= 1, got {getattr(self, name)}")
        if self.settle_samples < 0:
            raise ValueError(f"decision settle_samples must be >= 0, got {self.settle_samples}")
        if not (self.healthy_threshold > 0 and self.damaged_threshold > 0):
            raise ValueError("decision thresholds must be > 0 (calibrate them from a healthy run)")
        if not 0 < self.hysteresis <= 1:
            raise ValueError(f"decision hysteresis must be in (0, 1], got {self.hysteresis}")
        return self


class WindowedRms:
    """sqrt of the mean of the last W values of ‖v‖² (running sum, O(1) per sample)."""

    def __init__(self, window: int):
        self.window = window
        self._values: deque[float] = deque()
        self._sum = 0.0

    def push(self, squared_norm: float) -> float:
        self._values.append(squared_norm)
        self._sum += squared_norm
        if len(self._values) > self.window:
            self._sum -= self._values.popleft()
        return float(np.sqrt(max(self._sum, 0.0) / len(self._values)))


@dataclass
class Decision:
    status: Status
    changed: bool
    healthy_statistic: float
    damaged_statistic: float
    onset_sample: int | None


class DamageDecision:
    def __init__(self, config: DecisionConfig):
        self.cfg = config.validate()
        self._j1 = WindowedRms(config.window_samples)
        self._j2 = WindowedRms(config.window_samples)
        self.status = Status.HEALTHY
        self._candidate = Status.HEALTHY
        self._candidate_count = 0
        self._quiet_count = 0
        self._excursion_start: int | None = None
        self.k = 0

    def _raw(self, j1: float, j2: float) -> Status:
        """The §11.3.2.3 rule, with hysteresis for the state already declared."""
        h1 = self.cfg.healthy_threshold * (self.cfg.hysteresis if self.status == Status.DAMAGED else 1.0)
        h2 = self.cfg.damaged_threshold * (self.cfg.hysteresis if self.status == Status.DISTURBANCE else 1.0)
        if self.status == Status.DAMAGED:
            # Latched: once damage is declared, the coupled model's re-convergence transient is
            # not a new event; only a return of the healthy model (J1 ≤ hysteresis·η1) clears it.
            return Status.DAMAGED if j1 > h1 else Status.HEALTHY
        if j2 > h2:
            return Status.DISTURBANCE
        return Status.DAMAGED if j1 > h1 else Status.HEALTHY

    def step(self, scaled_residual_healthy: np.ndarray, scaled_residual_damaged: np.ndarray) -> Decision:
        r1_sq = float(scaled_residual_healthy @ scaled_residual_healthy)
        j1 = self._j1.push(r1_sq)
        j2 = self._j2.push(float(scaled_residual_damaged @ scaled_residual_damaged))
        k = self.k
        self.k += 1
        if np.sqrt(r1_sq) > self.cfg.healthy_threshold:
            self._quiet_count = 0
            if self._excursion_start is None:
                self._excursion_start = k
        else:
            self._quiet_count += 1
            if self._quiet_count >= self.cfg.quiet_samples and self.status != Status.DAMAGED:
                self._excursion_start = None
        if k < self.cfg.settle_samples:
            return Decision(self.status, False, j1, j2, None)
        raw = self._raw(j1, j2)
        if raw == self._candidate:
            self._candidate_count += 1
        else:
            self._candidate, self._candidate_count = raw, 1
        changed = False
        if raw != self.status and self._candidate_count >= self.cfg.persistence_samples:
            self.status, changed = raw, True
        onset = self._excursion_start if (changed and self.status == Status.DAMAGED) else None
        return Decision(self.status, changed, j1, j2, onset)
