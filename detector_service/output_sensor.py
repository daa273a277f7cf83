"""Output-sensor bias detection of dissertation §12.2.2.2, in discrete time (pure).

The output sensor (12.2.4): zy = ky y + θbyᵀ fy(t), fy known (a constant, or sin ω t as in §12.3).
The text writes the plant's transfer function y = (Z(s) / P(s))[u], P monic of degree n, through a
stable monic filter Λ(s) of degree n, (12.2.5): y = (Z / Λ)[u] + ((Λ − P) / Λ)[y]; substituting
y = (zy − θbyᵀ fy) / ky gives the output sensor as a static linear regression (12.2.6):

    zy = θuᵀ φu + θzᵀ φz + θbfᵀ fy + Σi θiᵀ φi,   φu, φz, φi = [1, s, …, s^(n−1)] / Λ(s) [u, zy, fyi].

Discrete time: the sampled plant is y = (Z(z) / P(z))[u], P of degree n, Z of degree ≤ n − 1 (the
sample-and-hold delays every input by one sample), and the same algebra holds with Λ(z) = (z − λ)^n,
λ = exp(−T / τΛ). Basis of the filtered signals: the discrete Laguerre network (LaguerreChain),
which spans exactly [1, z, …, z^(n−1)] / Λ(z) and, unlike the monomials, is not nearly collinear
when λ is near 1. The bias terms θbfᵀ fy + Σ θiᵀ φi: for a constant fy every term is (after the
filter's transient λ^k) the constant 1; for fy = sin ω t every φi is a combination of sin ω t and
cos ω t. So the total model carries [1, sin ω t, cos ω t], the same span with three parameters:

    total model       ẑy = θuᵀ φu + θzᵀ φz + θbᵀ [1, sin ω t, cos ω t]       (12.2.37)
    bias-free model   ẑy = θuᵀ φu + θzᵀ φz                                    (12.2.41)

each with ey = ẑy − zy. The laws (12.2.39)–(12.2.40) converge to the least-squares fit of the data;
this module takes that fit directly, over a sliding window refreshed every solve_every samples
(numpy lstsq), like the effectiveness monitor. Why: normalised least squares with forgetting
(estimators.LeastSquaresPredictor), tried first on the §12.3 loop, wound up in the bias-free
model's weakly excited directions and burst (residual power 1e-11 → 4 within seconds), and after a
gain change both models took minutes to re-converge. Prop. 12.2.2: the total model's ey → 0.
Without a bias the bias-free model tracks as well (a gain ky only rescales θu); with one it cannot
(12.2.41): the detection criterion. Decision: the mean ey² (scaled by the channel's nominal
amplitude) of each model over the window, R = P_bias-free − P_total; bias when R exceeds the
threshold and the total model explains at least min_confidence of the bias-free residual
(1 − P_total / P_bias-free), for the persistence time; cleared below half the threshold. A window
that holds a gain change is fitted better by the total model too (its bias terms take part of the
change's transient: confidence 0.97 on the §12.3 loop), so the persistence must exceed the window:
a gain change has left the window by then, a bias has not.

The order matters, both ways. Fewer than n leave the plant's own dynamics in both residuals, and
the total model's bias terms fit part of them (on the §12.3 loop with order 3, R already exceeded
the threshold 20 s before the bias, whose onset was then estimated at 10 s instead of 30 s). More than n let the
bias-free model absorb a bias whose signal satisfies a recurrence: sin ω t is annihilated by
z² − 2 cos(ωT) z + 1, a constant by z − 1, so with n + 2 (n + 1) filtered signals
P(z)(z² − 2 cos(ωT) z + 1) zy is an exact bias-free relation (the internal-model principle;
tests/test_output_sensor.py shows it). The order is the configuration's, the plant's order from
the chosen inputs to the output; it is not estimated (the sampled Hankel matrix of the 9-state
linear GTM has no clear rank gap at T = 0.02 s). The text gives no Λ. Its poles set how much of the
bias the bias-free model cannot absorb, P(z)/Λ(z)[fy]: on the §12.3 loop a 1° sin 2t bias leaves
R = 1e-3 deg² with τΛ = 1 s and 5e-9 deg² with τΛ = 0.1 s (the slow filter is the default). A gain fault on an absolute
reading whose trim value is not 0 reads (ky − 1) y0 as a constant bias about the trim, and is reported as one.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from ftc_bus.ranges import Count, NonNegative, OpenFraction, Positive
from detector_service.sensor_bank import KnownSignal
from ftc_bus.messages import STATE_ORDER


@dataclass(frozen=True)
class OutputSensorSettings:
    """[detector.output_sensor]: the check of §12.2.2.2, off without a channel."""
    channel: str = ""                        # the output sensor checked (a STATE_ORDER name)
    inputs: tuple[str, ...] = ()             # the inputs its model takes (default the detector's)
    order: Count = 0                         # n: the plant's order from those inputs to the output (>= 1 when on)
    signal_radps: float = 0.0                # the known bias signal: sin(ω t), 0: a constant
    filter_s: Positive = 1.0                 # τΛ of Λ(z) = (z − exp(−T/τΛ))^n
    window_s: Positive = 10.0
    threshold: Positive = 1e-4               # on R = P_bias-free − P_total (scaled units²)
    min_confidence: OpenFraction = 0.5       # and 1 − P_total / P_bias-free at least this
    persistence_s: Positive = 12.0           # longer than the window (module docstring)
    settle_s: NonNegative = 20.0


@dataclass(frozen=True)
class OutputSensorConfig:
    """OutputSensorSettings resolved on a model: samples, the scales of the output and its inputs."""
    period_s: float
    order: int
    input_scale: tuple[float, ...]           # nominal amplitude of each input (regressor scaling)
    output_scale: float                      # nominal amplitude of the output (residual scaling)
    signal: KnownSignal                      # fy
    filter_tau_s: float
    window_samples: int
    threshold: float
    persistence_samples: int
    settle_samples: int
    min_confidence: float
    solve_every_samples: int = 10


@dataclass(frozen=True)
class OutputSensorDecision:
    biased: bool
    changed: bool
    explained: float                         # R over the window
    onset_sample: int | None
    confidence: float = 0.0                  # 1 − P_total / P_bias-free


class LaguerreChain:
    """The discrete Laguerre network of one signal (or a vector of them, filtered alike):
    L1 = √(1 − λ²) / (z − λ), Lj = L(j−1) · (1 − λ z) / (z − λ). Lj = √(1 − λ²) (1 − λ z)^(j−1)
    (z − λ)^(n−j) / Λ(z): n independent polynomials of degree n − 1 over Λ(z) = (z − λ)^n, so the
    chain spans [1, z, …, z^(n−1)] / Λ(z) of (12.2.6), and for a white signal its outputs are
    orthonormal (the monomials, or a cascade of low-passes, are nearly collinear when λ is near 1).
    step(s(k)) returns the chain at k + 1."""

    def __init__(self, order: int, pole: float, width: int):
        self.pole, self.gain = pole, math.sqrt(1.0 - pole * pole)
        self.x = np.zeros((order, width))

    def step(self, s: np.ndarray) -> np.ndarray:
        lam, previous = self.pole, self.x
        new = np.empty_like(previous)
        new[0] = lam * previous[0] + self.gain * s
        for j in range(1, len(new)):       # the all-pass (1 − λ z)/(z − λ): y(k+1) = λ y(k) + v(k) − λ v(k+1)
            new[j] = lam * previous[j] + previous[j - 1] - lam * new[j - 1]
        self.x = new
        return new.ravel()


class OutputSensorCheck:
    def __init__(self, cfg: OutputSensorConfig):
        if not (cfg.order >= 1 and cfg.period_s > 0 and cfg.filter_tau_s > 0 and cfg.output_scale > 0
                and cfg.input_scale and min(cfg.input_scale) > 0 and cfg.threshold > 0
                and 0.0 < cfg.min_confidence < 1.0 and cfg.settle_samples >= 0
                and min(cfg.window_samples, cfg.persistence_samples, cfg.solve_every_samples) >= 1):
            raise ValueError(f"output-sensor check: need order >= 1, period, filter_tau_s, output and input scales, "
                             f"threshold > 0, min_confidence in (0, 1), window, persistence and solve_every >= 1 "
                             f"sample; got {cfg}")
        self.cfg = cfg
        pole = math.exp(-cfg.period_s / cfg.filter_tau_s)
        self._filter_u = LaguerreChain(cfg.order, pole, len(cfg.input_scale))
        self._filter_z = LaguerreChain(cfg.order, pole, 1)
        self._u_scale = np.asarray(cfg.input_scale, float)
        self._n_free = cfg.order * (len(cfg.input_scale) + 1)          # φu, φz: the bias-free model's columns
        self._phi_next: np.ndarray | None = None                        # φ(k + 1), built at k
        self._rows: deque = deque(maxlen=cfg.window_samples)           # [φ(k), zy(k)] of the window
        self.k = 0
        self.rejected = 0                    # samples not finite: skipped, counted
        self.biased = False
        self.explained, self.confidence = 0.0, 0.0
        self._pending = 0
        self._quiet_sample = 0

    def _bias_signals(self, t_s: float) -> np.ndarray:
        omega = self.cfg.signal.omega_radps
        if omega == 0.0:
            return np.ones(1)
        return np.array([1.0, math.sin(omega * t_s), math.cos(omega * t_s)])

    def step(self, zy: float, u: np.ndarray) -> OutputSensorDecision:
        """zy(k) (perturbation of the output reading) and u(k) (held over [kT, (k+1)T)); decision at k."""
        cfg = self.cfg
        u = np.asarray(u, float)
        if u.shape != self._u_scale.shape or not (math.isfinite(zy) and np.all(np.isfinite(u))):
            self.rejected += 1
            return OutputSensorDecision(self.biased, False, self.explained, None)
        z_scaled = zy / cfg.output_scale
        if self._phi_next is not None:
            self._rows.append(np.append(self._phi_next, z_scaled))
        self._phi_next = np.concatenate([self._filter_u.step(u / self._u_scale),
                                         self._filter_z.step(np.array([z_scaled])),
                                         self._bias_signals((self.k + 1) * cfg.period_s)])
        self.k += 1
        if self.k <= cfg.settle_samples or len(self._rows) < cfg.window_samples:
            return OutputSensorDecision(False, False, self.explained, None)
        if self.k % cfg.solve_every_samples == 0:
            self._solve()
        level = 0.5 * cfg.threshold if self.biased else cfg.threshold
        raw = self.explained > level and self.confidence >= cfg.min_confidence
        if self.explained < 0.5 * cfg.threshold:
            self._quiet_sample = self.k
        self._pending = self._pending + 1 if raw != self.biased else 0
        if self._pending < cfg.persistence_samples:
            return OutputSensorDecision(self.biased, False, self.explained, None)
        self.biased, self._pending = raw, 0
        return OutputSensorDecision(raw, True, self.explained, self._quiet_sample if raw else None, self.confidence)

    def _solve(self) -> None:
        """Both models' least-squares fits over the window (the values the laws (12.2.39)–(12.2.40)
        converge to on it): the mean squared ey of each, R and the confidence 1 − P_total / P_bias-free."""
        rows = np.asarray(self._rows)
        phi, zy = rows[:, :-1], rows[:, -1]
        power = []
        for columns in (phi[:, :self._n_free], phi):
            theta, *_ = np.linalg.lstsq(columns, zy, rcond=None)
            power.append(float(np.mean((columns @ theta - zy) ** 2)))
        self.explained = power[0] - power[1]
        self.confidence = float(np.clip(1.0 - power[1] / power[0], 0.0, 1.0)) if power[0] > 0 else 0.0


def output_check_for(cfg) -> tuple[OutputSensorCheck, int, tuple[int, ...]] | None:
    """The check a detector configuration (detector_service.config.DetectorConfig) asks for, with the
    output's index in the state and its inputs' indices among the detector's; None without
    output_sensor.channel. ValueError names what does not fit."""
    check = cfg.output_sensor
    if not check.channel:
        return None
    inputs = tuple(check.inputs) or tuple(cfg.inputs)
    unknown = ([check.channel] if check.channel not in STATE_ORDER else []) + [u for u in inputs if u not in cfg.inputs]
    if unknown:
        raise ValueError(f"output_sensor: channel must be a state name {STATE_ORDER} and inputs detector "
                         f"inputs {list(cfg.inputs)}; got {unknown}")
    if check.order < 1:
        raise ValueError(f"output_sensor.order: the plant's order from {list(inputs)} to {check.channel} "
                         f"must be >= 1, got {check.order}")
    channel, columns = STATE_ORDER.index(check.channel), tuple(cfg.inputs.index(u) for u in inputs)
    return OutputSensorCheck(OutputSensorConfig(
        period_s=cfg.period_s, order=check.order, input_scale=tuple(cfg.input_scale[j] for j in columns),
        output_scale=cfg.state_scale[channel], signal=KnownSignal(check.signal_radps),
        filter_tau_s=check.filter_s, window_samples=cfg.samples(check.window_s), threshold=check.threshold,
        persistence_samples=cfg.samples(check.persistence_s), settle_samples=cfg.settle_samples(check.settle_s),
        min_confidence=check.min_confidence)), channel, columns
