"""Sensor-uncertainty detection and isolation of dissertation §12.2.2, in discrete time (pure).

Sensors (12.2.1): z = Kx x + Θbxᵀ fx(t), each sensor i with its own known signals fxi (a constant
for a plain bias, sin(ω t) for the §12.3 biases). On the sampled plant x(k+1) = A x(k) + B u(k) the
sensor dynamics (12.2.2) become

    z(k+1) = Az z(k) + Bz u(k) + Θzᵀ fx(k) + Θbxᵀ fx(k+1),   Az = Kx A Kx⁻¹, Bz = Kx B,
    Θzᵀ = −Az Θbxᵀ  (column i: ai θbxiᵀ, ai the i-th column of −Az)              [discrete (12.2.2)]
          = Az z + Bz u + (Θz + Θbx)ᵀ fx(k) + T Θbxᵀ ḟx(k),   ḟx(k) = (fx(k+1) − fx(k)) / T

— the continuous ḟx becomes the difference quotient. The second form is the one estimated: fx(k)
and fx(k+1) are nearly collinear (a least-squares fit of them had singular values ~T times the
others, and the gradient law needed thousands of seconds), fx and ḟx are not (sin, cos, as in the
text). Each model of the bank predicts z(k+1) with the discrete counterpart of (12.2.22), run like
the chapter-11 estimators (estimators.NormalizedGradientPredictor):

    bias-free          ẑ(k+1) = Am em + Θᵀ [z; u]                                  (12.2.29)
    pattern S          ẑ(k+1) = Am em + Θᵀ [z; u; fS(k); ḟS(k)] (+ D β)            (12.2.33)

with, for each sensor i ∈ S whose known signal varies (sin ω t), a free estimate on fi(k) in every
row (Θ̂zi of (12.2.35), absorbing θ̂bxi's share) and one on ḟi(k) in row i only (T θ̂bxi, (12.2.36);
a structural mask), and the laws of (12.2.24)–(12.2.25) as normalised gradients. Prop. 12.2.1: the residual of the model
whose S contains the true pattern goes to 0; of the others (and of the bias-free one) it does not.

Ambiguity resolved (constant biases): with fi = 1 the two terms of (12.2.33) coincide, fi(k) =
fi(k+1) = 1, and Θ̂zi + ei θ̂bxi is a free offset vector: every single-sensor model then explains a
bias on any sensor and nothing is isolated. The text states the structure that isolates
(Θzi = ai θbxi, (12.2.32)) but estimates Θ̂zi freely; for constant biases this module uses that
structure, with the nominal model for ai: the bias enters along the known direction
di = (I − A) ei with one scalar estimate β̂i (the D β term). A channel with di = 0 (heading: ψ does
not enter the dynamics) cannot have its bias seen in the dynamics at all: `observable()` says so.

Every sensor of a pattern carries a constant bias term besides its known signal (fi = [1, sin ω t]):
a gain fault on an absolute reading brings one (next paragraph).

Gain faults (Kx ≠ I) are not bias uncertainty: Kx A Kx⁻¹ is another LTI model, which the adaptive
Âz, B̂z absorb (the text: the bias-free model converges for z = Kx x). On the GTM the detector runs on
perturbations of absolute readings, Δz = z − z0: a gain k on a channel whose trim value x0,i is not
0 reads (k − 1) x0,i as a constant bias, and is isolated as one (reported with the equivalent gain).

Isolation (§12.2.2.1, §12.3): per model the windowed mean of the scaled residual power
P_S = mean ‖S e_S‖²; the reduction R_S = P_∅ − P_S is what pattern S explains beyond the bias-free
model. Bias declared when max R_S > η (η calibrated on nominal flight); the isolated pattern is the
smallest S that explains the data, P_S ≤ κ min P + floor (the residual "converges to zero": to the
best model's floor, which is noise; the §12.3 truth table: the true pattern's model and its
supersets reach it, its subsets keep what the missing sensor adds — a share of P_∅ that can be
small, so a rule on the share of P_∅ explained would not separate them). Bank growth: every pattern of at most
`max_faulty` of the observable channels, 1 + n + n(n−1)/2 models for max_faulty = 2 — it grows as
n², not 2ⁿ, on the assumption that no more than two sensors fail at once.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from detector_service.estimators import LeastSquaresPredictor, NormalizedGradientPredictor
from ftc_bus.ranges import AtLeastOne, AtLeastUnity, NonNegative, Positive, UnitInterval
from ftc_bus.messages import STATE_ORDER
from ftc_aircraft.operating_point import OperatingPoint


@dataclass(frozen=True)
class KnownSignal:
    """fi(t) of sensor i's bias (2.1.17): a constant (omega 0) or sin(ω t)."""

    omega_radps: float = 0.0

    def at(self, t_s: float) -> float:
        return 1.0 if self.omega_radps == 0.0 else math.sin(self.omega_radps * t_s)


@dataclass(frozen=True)
class SensorBankSettings:
    """[detector.sensor_bank]: the chapter-12 sensor-bias bank, off without channels."""
    channels: tuple[str, ...] = ()          # the candidate sensors (STATE_ORDER names)
    states: tuple[str, ...] = ()            # the block of states the bank models (default every state; §12.3:
    inputs: tuple[str, ...] = ()            # the longitudinal states and the elevator), and its inputs
                                            # (default the detector's)
    signal_radps: tuple[float, ...] = ()    # each channel's known bias signal sin(ω t) (0, or (): a constant)
    max_faulty: AtLeastOne = 2
    window_s: Positive = 10.0
    smoothing_s: NonNegative = 0.0          # moving average of the residual before its power is taken (0: none)
    threshold: Positive = 1e-3              # η on max R_S
    fit_ratio: AtLeastUnity = 2.0           # κ: pattern S explains the data if P_S <= κ min P + fit_floor
    fit_floor: NonNegative = 0.0
    persistence_s: Positive = 1.0
    settle_s: NonNegative = 50.0
    forgetting: UnitInterval = 0.999        # λ of normalised least squares (P(0) = μ I); 1: none, 0: the gradient law
    mu: Positive = 1.0                      # <= 100 (bank_for: larger least-squares priors went non-finite)
    bias_gain: NonNegative = 0.01           # γβ of the gradient law (scaled coordinates, unit directions):
                                            # slow, so that β̂ estimates a constant, not a varying residual


@dataclass(frozen=True)
class SensorBankConfig:
    """SensorBankSettings resolved on a model: samples, channel and input indices, the detector's scales."""
    period_s: float
    state_scale: tuple[float, ...]          # nominal amplitude of each channel (residual and regressor scaling)
    input_scale: tuple[float, ...]
    signals: dict                           # channel index -> KnownSignal (channels not listed: constant)
    channels: tuple[int, ...]               # candidate sensors (empty: every observable channel)
    max_faulty: int
    window_samples: int
    smoothing_samples: int
    threshold: float
    fit_ratio: float
    fit_floor: float
    persistence_samples: int
    settle_samples: int
    mu: float
    bias_gain: float
    forgetting: float | None                # None: the gradient law
    states: tuple[int, ...]                 # empty: every state
    inputs: tuple[int, ...]                 # empty: every input
    am: float = 0.0


class PatternModel:
    """One model of the bank: the sensors S whose bias terms it carries (empty: bias-free). It runs in
    scaled coordinates z̃ = S z, ũ = Su u (S = diag(1 / state_scale)): Ã = S A S⁻¹, B̃ = S B Su⁻¹,
    Γ = μ I, d̃i = (I − Ã) ei, so that every channel adapts alike and the residual is the scaled one."""

    def __init__(self, A, B, pattern: tuple[int, ...], cfg: SensorBankConfig):
        n, m = B.shape
        self.pattern = pattern
        self._sx, self._su = np.asarray(cfg.state_scale, float), np.asarray(cfg.input_scale, float)
        A_s = A * self._sx[None, :] / self._sx[:, None]
        B_s = B * self._su[None, :] / self._sx[:, None]
        self.varying = [i for i in pattern if cfg.signals.get(i, KnownSignal()).omega_radps != 0.0]
        self.constant = list(pattern)      # every sensor of S may also carry a constant bias (fi = 1)
        self._signals = [cfg.signals[i] for i in self.varying]
        q = len(self.varying)
        theta0 = np.vstack([A_s.T, B_s.T, np.zeros((2 * q, n))])    # Θ(0) = [Ãᵀ; B̃ᵀ; 0]: the nominal model
        mask = np.ones_like(theta0)
        for j, i in enumerate(self.varying):                  # T θ̂bxi on ḟi(k) in row i only (12.2.36)
            mask[n + m + q + j, :] = 0.0
            mask[n + m + q + j, i] = 1.0
        # d̃i normalised to unit length, so that every structured bias adapts at the same rate whatever
        # its coupling (β̂i is then the bias in scale units times ‖d̃i‖)
        d = (np.eye(n) - A_s)[:, self.constant]
        self._direction_norm = np.linalg.norm(d, axis=0)
        self._directions = d / self._direction_norm if self.constant else None
        self.predictor: NormalizedGradientPredictor | LeastSquaresPredictor
        if cfg.forgetting is None:
            self.predictor = NormalizedGradientPredictor(theta0, cfg.mu * np.eye(len(theta0)), cfg.am, mask,
                                                         len(self.constant), cfg.bias_gain)
        else:
            self.predictor = LeastSquaresPredictor(theta0, cfg.mu, cfg.am, cfg.forgetting, mask, len(self.constant))

    def step(self, z: np.ndarray, u: np.ndarray, t_s: float, period_s: float) -> np.ndarray:
        """z(k), u(k) held over [kT, (k+1)T), t = kT; returns the scaled residual S e(k)."""
        z_s = z / self._sx
        now = [sig.at(t_s) for sig in self._signals]
        rate = [(sig.at(t_s + period_s) - f) / period_s for sig, f in zip(self._signals, now)]
        f = now + rate
        return self.predictor.step(z_s, np.concatenate([z_s, u / self._su, f]), self._directions)

    def bias_estimates(self) -> dict[int, float]:
        """Constant biases β̂i (channel unit) of the structured terms."""
        return {i: float(b / norm * self._sx[i])
                for i, b, norm in zip(self.constant, self.predictor.beta, self._direction_norm)}


@dataclass(frozen=True)
class SensorDecision:
    biased: tuple[int, ...] | None     # isolated pattern (None: no bias declared)
    changed: bool
    explained: float                   # max R_S
    onset_sample: int | None
    confidence: float = 0.0            # 1 − P_S / P_∅ of the isolated pattern (share of the residual it explains)


class SensorBank:
    def __init__(self, A, B, cfg: SensorBankConfig):
        """A, B: the whole sampled model; the bank takes cfg.states and cfg.inputs of it. Channels,
        signals and the patterns it reports are indices of the whole state."""
        A, B = np.asarray(A, float), np.asarray(B, float)
        n, m = B.shape
        if len(cfg.state_scale) != n or len(cfg.input_scale) != m or min(cfg.state_scale) <= 0 \
                or min(cfg.input_scale) <= 0:
            raise ValueError(f"sensor bank: need {n} state and {m} input scales > 0")
        self.states = tuple(cfg.states) or tuple(range(n))
        self.inputs = tuple(cfg.inputs) or tuple(range(m))
        outside = [i for i in self.states + tuple(cfg.channels) if not 0 <= i < n] + \
                  [j for j in self.inputs if not 0 <= j < m] + [i for i in cfg.channels if i not in self.states]
        if outside:
            raise ValueError(f"sensor bank: states, inputs or channels {outside} outside the model or the block")
        local = {g: i for i, g in enumerate(self.states)}
        A, B = A[np.ix_(self.states, self.states)], B[np.ix_(self.states, self.inputs)]
        n, m = B.shape
        cfg = dataclasses.replace(
            cfg, state_scale=tuple(cfg.state_scale[i] for i in self.states),
            input_scale=tuple(cfg.input_scale[j] for j in self.inputs),
            signals={local[g]: sig for g, sig in cfg.signals.items() if g in local},
            channels=tuple(local[g] for g in cfg.channels), states=(), inputs=())
        if not (cfg.fit_ratio >= 1 and cfg.fit_floor >= 0 and cfg.max_faulty >= 1
                and min(cfg.window_samples, cfg.smoothing_samples) >= 1
                and cfg.threshold > 0):
            raise ValueError(f"sensor bank: need threshold > 0, fit_ratio >= 1, fit_floor >= 0, max_faulty >= 1, "
                             f"window >= 1; got {cfg}")
        self.cfg = cfg
        self.n = n
        candidates = cfg.channels or tuple(i for i in range(n) if self.observable(A, cfg, i))
        local_patterns = [()] + [p for size in range(1, cfg.max_faulty + 1) for p in combinations(candidates, size)]
        self.models = [PatternModel(A, B, p, cfg) for p in local_patterns]
        self.patterns = [tuple(self.states[i] for i in p) for p in local_patterns]   # whole-state indices
        self._power = np.zeros((cfg.window_samples, len(self.models)))
        self._recent = np.zeros((cfg.smoothing_samples, len(self.models), n))   # the last residuals
        self.k = 0
        self.status: tuple[int, ...] | None = None
        self._pending: tuple[int, ...] | None = None
        self._pending_count = 0
        self._quiet_sample = 0

    @staticmethod
    def observable(A, cfg: SensorBankConfig, i: int) -> bool:
        """Can a bias on channel i be seen in the dynamics? A varying known signal always; a constant
        one only if (I − A) ei is not ~0 (relative to the residual scale of one sample of noise)."""
        if cfg.signals.get(i, KnownSignal()).omega_radps != 0.0:
            return True
        sx = np.asarray(cfg.state_scale, float)
        d = (np.eye(len(A)) - np.asarray(A, float))[:, i] * sx[i] / sx      # d̃i of a bias of one scale unit
        return float(np.linalg.norm(d)) > 1e-3

    def step(self, z: np.ndarray, u: np.ndarray) -> SensorDecision:
        """z(k) (perturbation of the readings) and u(k); decision at sample k."""
        cfg = self.cfg
        z, u = np.asarray(z, float)[list(self.states)], np.asarray(u, float)[list(self.inputs)]
        t = self.k * cfg.period_s
        self._recent[self.k % cfg.smoothing_samples] = [model.step(z, u, t, cfg.period_s) for model in self.models]
        smoothed = self._recent[:min(self.k + 1, cfg.smoothing_samples)].mean(axis=0)
        self._power[self.k % cfg.window_samples] = np.einsum("ij,ij->i", smoothed, smoothed)
        self.k += 1
        filled = min(self.k, cfg.window_samples)
        power = self._power[:filled].mean(axis=0)
        explained = power[0] - power
        best = float(explained.max())
        if self.k <= cfg.settle_samples:
            return SensorDecision(None, False, best, None)
        raw, share = None, 0.0
        if best > cfg.threshold:
            fit = power <= cfg.fit_ratio * power.min() + cfg.fit_floor
            size = min(len(p) for j, p in enumerate(self.patterns) if fit[j])
            j = min((j for j, p in enumerate(self.patterns) if fit[j] and len(p) == size), key=lambda j: power[j])
            if j:                                           # j = 0: the bias-free model fits as well
                raw, share = self.patterns[j], float(1.0 - power[j] / power[0])
        elif best < 0.5 * cfg.threshold:
            self._quiet_sample = self.k
        if raw != self.status and raw == self._pending:
            self._pending_count += 1
        else:
            self._pending, self._pending_count = raw, 1 if raw != self.status else 0
        if raw != self.status and self._pending_count >= cfg.persistence_samples:
            self.status, self._pending_count = raw, 0
            onset = self._quiet_sample if raw is not None else None
            return SensorDecision(raw, True, best, onset, share)
        return SensorDecision(self.status, False, best, None)

    def explained(self) -> dict[tuple[int, ...], float]:
        """R_S of every pattern over the current window."""
        power = self._power[:min(self.k, self.cfg.window_samples)].mean(axis=0)
        return {p: float(power[0] - power[j]) for j, p in enumerate(self.patterns)}

    def residual_power(self) -> dict[tuple[int, ...], float]:
        """P_S of every pattern over the current window (the bias-free model is ())."""
        power = self._power[:min(self.k, self.cfg.window_samples)].mean(axis=0)
        return {p: float(power[j]) for j, p in enumerate(self.patterns)}


def bank_for(cfg, op: OperatingPoint) -> SensorBank | None:
    """The bank a detector configuration (detector_service.config.DetectorConfig) asks for, on the
    operating point's sampled model and the detector's inputs; None without sensor_bank.channels.
    ValueError names what does not fit."""
    bank = cfg.sensor_bank
    if not bank.channels:
        return None
    unknown = [c for c in bank.channels if c not in STATE_ORDER]
    if unknown or len(bank.signal_radps) not in (0, len(bank.channels)):
        raise ValueError(f"sensor_bank.channels: must be state names {STATE_ORDER} (got unknown {unknown}) "
                         f"and sensor_bank.signal_radps empty or one per channel")
    if not 0.0 <= bank.forgetting <= 1.0 or not 0.0 < bank.mu <= 100.0:
        raise ValueError(f"sensor_bank: forgetting must be in [0, 1] and mu in (0, 100] "
                         f"(larger least-squares priors went non-finite), got {bank.forgetting}, {bank.mu}")
    B, _u0 = op.input_columns(cfg.inputs)
    unknown = [c for c in bank.states if c not in STATE_ORDER] + [u for u in bank.inputs if u not in cfg.inputs]
    if unknown:
        raise ValueError(f"sensor_bank: states must be state names and inputs detector inputs; {unknown}")
    channels = tuple(STATE_ORDER.index(c) for c in bank.channels)
    omegas = bank.signal_radps or (0.0,) * len(channels)
    return SensorBank(op.A.copy(), B, SensorBankConfig(
        period_s=cfg.period_s, state_scale=cfg.state_scale, input_scale=cfg.input_scale,
        signals={i: KnownSignal(w) for i, w in zip(channels, omegas)}, channels=channels,
        max_faulty=bank.max_faulty, window_samples=cfg.samples(bank.window_s),
        smoothing_samples=cfg.samples(bank.smoothing_s) if bank.smoothing_s > 0 else 1,
        threshold=bank.threshold, fit_ratio=bank.fit_ratio, fit_floor=bank.fit_floor,
        persistence_samples=cfg.samples(bank.persistence_s), settle_samples=cfg.settle_samples(bank.settle_s),
        mu=bank.mu, bias_gain=bank.bias_gain, forgetting=bank.forgetting or None,
        states=tuple(STATE_ORDER.index(c) for c in bank.states),
        inputs=tuple(cfg.inputs.index(u) for u in bank.inputs)))
