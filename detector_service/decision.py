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
A declared damage is latched against the disturbance rule (see `_raw`). With `latch` it is latched
for good: structural damage does not heal, but the healthy model re-adapts to the damaged aircraft
(on the GTM its evidence ended 26–46 s after the declaration for the flap and the stabilizer) and
the §11.3.2.3 rule would then read "healthy". A latched decision stays DAMAGED; the moment the rule
would have cleared it is reported once (`Decision.evidence_ended`), so the operator learns that the
models now fit the damaged aircraft instead of reading that the damage went away.
Onset: the first sample, after the last quiet interval, at which ‖S em1‖ exceeded η1.
Decisions are inhibited during the settling time after start (parameters converging).

Coupling CUSUM (coupling_drift ν > 0; for noisy, turbulent flight): sensor noise and turbulence give
both models the same residual floor, which hides the damage in J1 alone (on the nonlinear GTM with
noise and light turbulence the healthy J1 and J2 were within 1 % of each other, and 25 % of the wing
raised J1 by only ~35 %). What the damage adds is the coupling the healthy model cannot represent:
the extra residual power d(k) = ‖S em1(k)‖² − ‖S em2(k)‖², ≈ 0 on average in healthy flight
(whatever the floor), > 0 once the plant couples. Page's CUSUM accumulates it,
    g(k) = min(max(0, g(k−1) + d(k) − ν), g_max),
and the damage rule becomes g > η1 (η1 = healthy_threshold, now on g; calibrated the same way from
nominal flight); the cap g_max lets a condition that clears (the healthy model re-converges, d < ν)
clear in bounded time: g_max = max(2 η1, hysteresis·η1 + ν·hold), so that a declared damage is held
at least `hold_samples` once the evidence stops (with 2 η1 alone the hold is (2 − hysteresis) η1 / ν
samples: 2.5 s for the 90 kt GTM pair ν = 0.1, η1 = 7.07, where the healthy model re-adapts to a lost
stabilizer within seconds and the alert cleared 3 s after it was raised). Onset estimate: the sample
after g last left zero, unless a single sample in the ONSET_LOOKBACK_WINDOWS windows before that had
d > η1 on its own (the jump a sudden damage gives at its onset, before both models re-converge and
the steady evidence builds up): then the latest such sample. The disturbance rule
stays on J2, after the damage rule (g > η1 is damage whatever J2 says: the CUSUM already cancels
what both models share). A damage onset spikes both residuals, and the spike holds J2 up for one
window, the transient right after it a few samples longer: disturbance_persistence (set to the
window plus the persistence) keeps that from being declared a disturbance (at the window alone,
the GTM's flap loss at 100 kt was a DISTURBANCE for 2 s, declared the sample the spike left).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from enum import IntEnum
from typing import Callable

import numpy as np


# How far before the CUSUM's start a jump is taken as the onset: with the multi-seed GTM drift (ν = 0.1
# at 90 kt) the steady evidence of the 25 % wing loss began 34 s after its jump, beyond one 20 s window.
# A single sample with d > η1 is not seen in nominal flight (the largest nominal g, which bounds d − ν,
# stayed below 0.5 η1 over 8 × 600 s), so the longer look-back does not pick up noise.
ONSET_LOOKBACK_WINDOWS = 3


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
    hysteresis: float
    coupling_drift: float           # ν of the coupling CUSUM (0: the windowed J1 rule)
    disturbance_persistence_samples: int   # 0: persistence_samples; set it to window + persistence so
                                           # that one transient (it inflates J2 for one window) is not one
    hold_samples: int               # coupling CUSUM: least hold of a declared damage (its cap, above)
    latch: bool                     # a declared damage is never cleared (module docstring)
    quiet_samples: int = 50         # consecutive quiet samples that end an excursion (onset estimate)

    def validate(self) -> "DecisionConfig":
        for name in ("window_samples", "persistence_samples", "quiet_samples"):
            if getattr(self, name) < 1:
                raise ValueError(f"decision {name} must be >= 1, got {getattr(self, name)}")
        if self.settle_samples < 0:
            raise ValueError(f"decision settle_samples must be >= 0, got {self.settle_samples}")
        if not (self.healthy_threshold > 0 and self.damaged_threshold > 0):
            raise ValueError("decision thresholds must be > 0 (calibrate them from a healthy run)")
        if self.disturbance_persistence_samples < 0:
            raise ValueError("decision disturbance_persistence_samples must be >= 0, "
                             f"got {self.disturbance_persistence_samples}")
        if self.hold_samples < 0:
            raise ValueError(f"decision hold_samples must be >= 0, got {self.hold_samples}")
        if not self.coupling_drift >= 0:
            raise ValueError(f"decision coupling_drift must be >= 0, got {self.coupling_drift}")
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
    evidence_ended: bool = False    # latched damage: the rule would have cleared it at this sample (once)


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
        self._cusum = 0.0                       # g(k) of the coupling CUSUM
        self._cusum_start = 0                   # the sample after g last left zero
        self._jumps: deque[int] = deque()       # recent samples whose d alone exceeded η1
        self.k = 0
        self._inhibit_until = 0
        self.latched = False                    # a latched damage whose evidence has ended

    def inhibit(self, samples: int) -> None:
        """No decision for the next `samples` samples, and the CUSUM restarts from zero: a
        scheduled operating-point change (§11.4.2 case III) moves the trim both models are fitted
        about, a transient that is neither damage nor disturbance ([TEXT SILENT] how the text
        switches (x0, u0); docs/theory.md, T10, recommends inhibiting decisions while it settles)."""
        self._inhibit_until = max(self._inhibit_until, self.k + samples)
        self._cusum, self._cusum_start = 0.0, self._inhibit_until

    def _raw(self, j1: float, j2: float) -> Status:
        """The §11.3.2.3 rule, with hysteresis for the state already declared."""
        h1 = self.cfg.healthy_threshold * (self.cfg.hysteresis if self.status == Status.DAMAGED else 1.0)
        h2 = self.cfg.damaged_threshold * (self.cfg.hysteresis if self.status == Status.DISTURBANCE else 1.0)
        if self.status == Status.DAMAGED:
            # Latched: once damage is declared, the coupled model's re-convergence transient is
            # not a new event; only a return of the healthy model (J1 ≤ hysteresis·η1) clears it.
            return Status.DAMAGED if j1 > h1 else Status.HEALTHY
        if self.cfg.coupling_drift > 0 and j1 > h1:
            # the CUSUM already cancels what both models share: coupling evidence is damage even
            # while the coupled model's own re-convergence transient keeps J2 up
            return Status.DAMAGED
        if j2 > h2:
            return Status.DISTURBANCE
        return Status.DAMAGED if j1 > h1 else Status.HEALTHY

    def step(self, scaled_residual_healthy: np.ndarray, scaled_residual_damaged: np.ndarray) -> Decision:
        """The residuals em1, em2 of one sample, scaled (S em); returns the decision with the damage
        statistic (J1, or g of the coupling CUSUM) and J2."""
        r1_sq = float(scaled_residual_healthy @ scaled_residual_healthy)
        r2_sq = float(scaled_residual_damaged @ scaled_residual_damaged)
        j1 = self._j1.push(r1_sq)
        j2 = self._j2.push(r2_sq)
        k = self.k
        self.k += 1
        if self.cfg.coupling_drift > 0:
            return self._decide(k, self._coupling_cusum(k, r1_sq - r2_sq), j2, self._coupling_onset)
        if np.sqrt(r1_sq) > self.cfg.healthy_threshold:
            self._quiet_count = 0
            if self._excursion_start is None:
                self._excursion_start = k
        else:
            self._quiet_count += 1
            if self._quiet_count >= self.cfg.quiet_samples and self.status != Status.DAMAGED:
                self._excursion_start = None
        return self._decide(k, j1, j2, lambda: self._excursion_start)

    def _coupling_cusum(self, k: int, extra_power: float) -> float:
        """g(k) = min(max(0, g(k−1) + d(k) − ν), g_max), d = ‖S em1‖² − ‖S em2‖²."""
        c = self.cfg
        g = self._cusum + extra_power - c.coupling_drift
        if g <= 0:
            g, self._cusum_start = 0.0, k + 1
        cap = max(2 * c.healthy_threshold, c.hysteresis * c.healthy_threshold + c.coupling_drift * c.hold_samples)
        self._cusum = min(g, cap)
        if extra_power > self.cfg.healthy_threshold:
            self._jumps.append(k)
        while self._jumps and self._jumps[0] < k - 10 * self.cfg.window_samples:   # bounded memory
            self._jumps.popleft()
        return self._cusum

    def _coupling_onset(self) -> int:
        """The latest jump within ONSET_LOOKBACK_WINDOWS windows before the CUSUM's start, else its start."""
        lookback = ONSET_LOOKBACK_WINDOWS * self.cfg.window_samples
        earlier = [j for j in self._jumps if self._cusum_start - lookback <= j < self._cusum_start]
        return earlier[-1] if earlier else self._cusum_start

    def _decide(self, k: int, damage_statistic: float, j2: float, onset_of: Callable[[], int | None]) -> Decision:
        """The rules with persistence, after the settling time; onset_of() is asked only when damage is declared."""
        j1 = damage_statistic
        if k < self.cfg.settle_samples or k < self._inhibit_until:
            if k < self._inhibit_until:
                self._cusum = 0.0
            return Decision(self.status, False, j1, j2, None)
        raw = self._raw(j1, j2)
        if raw == self._candidate:
            self._candidate_count += 1
        else:
            self._candidate, self._candidate_count = raw, 1
        changed = ended = False
        needed = (self.cfg.disturbance_persistence_samples or self.cfg.persistence_samples
                  if raw == Status.DISTURBANCE else self.cfg.persistence_samples)
        if raw != self.status and self._candidate_count >= needed:
            if self.cfg.latch and self.status == Status.DAMAGED:
                ended, self.latched = not self.latched, True
            else:
                self.status, changed = raw, True
        onset = onset_of() if (changed and self.status == Status.DAMAGED) else None
        return Decision(self.status, changed, j1, j2, onset, ended)
