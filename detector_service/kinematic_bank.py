"""Sensor-fault isolation on the kinematic rows of the sensor dynamics (pure).

Chapter 12's bank fits every row of (12.2.2) adaptively. On the nonlinear GTM that fails (README:
the adaptive Âz, B̂z absorb a bias within samples, and slowed down they mistake the flight's own
trim changes for one). Three rows of (12.2.2) need no adaptation at all: the attitude kinematics,
exact whatever the aerodynamics, damage or turbulence,

    d/dt [φ, θ, ψ] = E(φ, θ) [p, q, r],   E = [[1, sφ tθ, cφ tθ], [0, cφ, −sφ], [0, sφ/cθ, cφ/cθ]].

The bias-free model of these rows is the sampled kinematics with the sensed values (trapezoid rule):

    e(k) = a(k+1) − a(k) − T/2 (E(k) ω(k) + E(k+1) ω(k+1)),   a = [φ, θ, ψ], ω = [p, q, r]

and e ≈ 0 with healthy sensors (noise and integration error aside). Each pattern-specific model
adds one parameter β along a known regressor h(k) (e ≈ β h), the (2.1.17) sensor model of one
sensor: a rate-gyro bias b (z = ω + b: h = −T/2 (E(k) + E(k+1)) ei, β = b), a rate-gyro gain k
(z = k ω: h = −T/2 (E(k) zi(k) + E(k+1) zi(k+1)) ei-column, β = 1 − 1/k), an attitude-sensor gain
k (z = k a: e ≈ (k − 1) Δa, with Δa taken from the gyros, h = T/2 (E(k) ω(k) + E(k+1) ω(k+1))j ej,
β = k − 1: the sensed Δa itself would put the attitude noise in both h and e). Over a sliding window of N samples the
least-squares β̂ = Σ hᵀe / Σ hᵀh explains R = (Σ hᵀe)² / Σ hᵀh of the residual power; the
statistic of pattern i is Ri / ηi, ηi its largest value in nominal flight times a margin
(`ftc calibrate`): a fault is declared when the largest statistic exceeds 1 for the persistence
time, and isolated as the pattern that explains most of the residual among those above 1 (one
fault at a time: a bank of 9 models, linear in the sensors). A gyro's gain and the gain of the
attitude it integrates into (q and θ, p and φ, r and ψ) differ only through the cross terms of E
(sin φ, tan θ: small in near-level flight): they form ambiguity pairs, and the confidence
1 − R(second) / R(isolated) says how well the pair was told apart. So do a gyro bias and the gain of
the attitude it integrates into while that rate keeps one sign over the window (r bias and ψ gain in
a steady turn). With isolation_confidence > 0 a fault is declared as soon as it is certain, but as
UNISOLATED (with the two patterns leading at that moment) while the confidence is below it; the pattern is named once
it is told apart (a status that names a pattern is not sent back to UNISOLATED). When the two
leaders are one axis's gain pair (q gain and θ gain) and together lead the third by
pair_confidence, the fault is isolated to that axis, (θ, AXIS_GAIN): as far as near-level flight
can tell. An r bias in a steady turn first looks like the yaw pair (r ≈ constant), but leads the
third by 0.3 at most; the gain faults' pairs lead it by 0.57–0.99 (README).

Samples outside the flight envelope (in_envelope: bank, pitch, body rates, angular acceleration)
are skipped and counted: in a departure the trapezoid rule's own error is larger than a sensor
fault's residual (GTM case 2 tumbled and the bank named one gyro or attitude gain after another).
Skipping has a price: over an unbroken run of samples the attitude sensors' noise telescopes,
Σ (a(k+1) − a(k)) = a(last) − a(first), and every skipped sample breaks the run and adds about
√2 σ of that noise to the window's sums. Skipping a damaged aircraft's roll ringing (90 isolated
samples in 80 s) raised a false q-bias alert this way, on kinematics consistent to 3e-5 rad (README).
So the envelope keeps every sample whose trapezoid error is below the noise, and only those, and
a missing sample (lost on the bus, a reading not finite) does not break the run: the next usable
sample's residual spans the gap, e = a(j) − a(i) − (j − i) T/2 (E(i) ω(i) + E(j) ω(j)), up to
MAX_BRIDGED_SAMPLES missing (one sample in 3 s lost and integrated over one period, as if nothing
were missing, raised a false fault on every test seed; spanned, none). The spanning residual enters
the window's sums with one period's regressors, as the samples it spans would (hᵀe, n hᵀh): so the
weights stay smooth across the gap and the attitude noise still telescopes (weighted by its span,
one sample lost every second raised false faults on 2 of 3 seeds; now not one in 0.3 s does).

Telling an attitude gain from its gyro's gain: the navigation rows. The position kinematics are as
exact as the attitude ones, and they take the attitude itself rather than its change: with the
GTM's earth-relative body velocities v_b (the state's u, v, w; wind changes the air data, not them),

    d/dt p_NED = R(φ, θ, ψ) v_b,   e_nav(k) = p(k+1) − p(k) − T/2 (R(k) v_b(k) + R(k+1) v_b(k+1)).

A gain k on attitude a_j (z = k a) puts e_nav ≈ β g_j with g_j = −T/2 Σ a_j ∂(R v_b)/∂a_j over the two
samples and β = k − 1, the attitude rows' estimate; a gain on its gyro puts nothing there. So when
the attitude rows isolate an axis's gain pair, the navigation β̂_nav = Σ g_jᵀe_nav / Σ g_jᵀg_j over
the same window names the sensor: the attitude's gain when β̂_nav / β̂ > NAV_SPLIT_RATIO, the gyro's
below, once |β̂| exceeds NAV_SIGNIFICANCE standard errors of β̂_nav (the residual's own RMS, which
bounds the noise, times √2: a velocity reading's noise enters two residuals). Measured on the
campaign's 90 kt flights: a θ gain of 1.1 gives β̂_nav = 0.09 (standard error 0.002) within 5 s of
the onset, a φ gain 0.07–0.09 (0.006); the gyros' gains ≈ 0 (README). Without positions (a model
that reports none) the axis stays the answer.

Not seen: a constant attitude bias (it cancels in a(k+1) − a(k); the navigation rows would see it,
the bank does not model it), biases of the other channels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ftc_bus.messages import STATE_ORDER
from ftc_bus.ranges import Confidence, NonNegative, Positive

RATES = ("p_radps", "q_radps", "r_radps")
ATTITUDE = ("phi_rad", "theta_rad", "psi_rad")
PATTERNS = tuple([(name, "bias") for name in RATES] + [(name, "gain") for name in RATES + ATTITUDE])
# rates: nominal flight stays within a few °/s. The 90 kt vertical-tail departure builds r to 30°/s
# in 0.8 s, and its samples between 15 and 30°/s (trapezoid errors of 2–5e-5 rad, of one sign, on
# the r-gain regressor ∝ r) took that pattern to 1.64 × its threshold with a 30°/s limit; 0.85 ×
# with 15°/s. The 22 campaign flights and 6 nominal ones decide exactly as with 30°/s (README)
ENVELOPE_PHI_RAD, ENVELOPE_THETA_RAD, ENVELOPE_RATE_RADPS = np.radians(45.0), np.radians(30.0), np.radians(15.0)
# nominal: ≈ 0.03 (IMU noise over one sample) to 0.1 (the probing sines); a damaged aircraft's
# ringing 1–1.5. In the 22 campaign flights every in-envelope sample whose trapezoid error (on the
# simulator's truth) exceeds 2e-4 rad changes its rates at 3 rad/s² or more: start-up, damage onsets
ENVELOPE_ACCEL_RADPS2 = 2.0
UNISOLATED = ("", "unisolated")    # a fault certain, two patterns explaining it alike
AXIS_GAIN = "axis gain"            # (attitude channel, AXIS_GAIN): that attitude's or its gyro's gain
# a gyro's gain and the gain of the attitude it integrates into: told apart only through E's cross terms
AXIS_PAIRS = {frozenset({(rate, "gain"), (angle, "gain")}): angle for rate, angle in zip(RATES, ATTITUDE)}
MAX_BRIDGED_SAMPLES = 2  # a residual spans up to this many missing samples; after a longer gap the run restarts
QUIET_LEVEL = 0.2       # a statistic below this is nominal: the onset estimate is the sample after the last such
NAV_SIGNIFICANCE = 4.0  # |β̂| in standard errors of the navigation β̂ needed to split an axis pair
NAV_SPLIT_RATIO = 0.5   # β̂_nav / β̂ above: the attitude sensor's gain; below: its gyro's
_RATE_INDEX = [STATE_ORDER.index(n) for n in RATES]
_ATT_INDEX = [STATE_ORDER.index(n) for n in ATTITUDE]
_VELOCITY_INDEX = [STATE_ORDER.index(n) for n in ("u_b_ftps", "v_b_ftps", "w_b_ftps")]


def in_envelope(attitude: np.ndarray, rates: np.ndarray, rate_change: np.ndarray, period_s: float) -> bool:
    """The flight the thresholds are calibrated in (nominal flight: |φ| ≈ 6°, rates of a few °/s):
    |φ| < ENVELOPE_PHI_RAD, |θ| < ENVELOPE_THETA_RAD, every body rate below ENVELOPE_RATE_RADPS and
    its change over the sample below ENVELOPE_ACCEL_RADPS2 × T (the trapezoid rule's error grows with
    the angular acceleration: a tumble crosses zero rate at its largest acceleration)."""
    return (abs(attitude[0]) < ENVELOPE_PHI_RAD and abs(attitude[1]) < ENVELOPE_THETA_RAD
            and float(np.max(np.abs(rates))) < ENVELOPE_RATE_RADPS
            and float(np.max(np.abs(rate_change))) < ENVELOPE_ACCEL_RADPS2 * period_s)


def kinematics_matrix(phi: float, theta: float) -> np.ndarray:
    """E(φ, θ): Euler-angle rates from body rates (ZYX)."""
    sp, cp, tt, ct = np.sin(phi), np.cos(phi), np.tan(theta), np.cos(theta)
    return np.array([[1.0, sp * tt, cp * tt], [0.0, cp, -sp], [0.0, sp / ct, cp / ct]])


def navigation_rates(attitude, velocity_body_ftps) -> tuple[np.ndarray, np.ndarray]:
    """(R(φ, θ, ψ) v_b, S) with R body-to-NED (ZYX) and row j of S = a_j ∂(R v_b)/∂a_j [ft/s]: the
    NED velocity and what a gain on attitude a_j adds to it per unit of k − 1 (closed form: ∂/∂ψ
    turns (N, E) into (−E, N))."""
    phi, theta, psi = (float(x) for x in attitude)
    u, v, w = (float(x) for x in velocity_body_ftps)
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    y1, z1 = cf * v - sf * w, sf * v + cf * w                # Rx(φ) v_b: its y and z
    x2, down = ct * u + st * z1, -st * u + ct * z1           # then Ry(θ): x and z (down)
    north, east = cp * x2 - sp * y1, sp * x2 + cp * y1        # then Rz(ψ)
    dy1_phi, dz1_phi = -sf * v - cf * w, y1                   # ∂/∂φ of Rx(φ) v_b
    dx2_phi, ddown_phi = st * dz1_phi, ct * dz1_phi
    dx2_theta, ddown_theta = -st * u + ct * z1, -ct * u - st * z1
    sensitivity = np.array([
        [phi * (cp * dx2_phi - sp * dy1_phi), phi * (sp * dx2_phi + cp * dy1_phi), phi * ddown_phi],
        [theta * cp * dx2_theta, theta * sp * dx2_theta, theta * ddown_theta],
        [-psi * east, psi * north, 0.0]])
    return np.array([north, east, down]), sensitivity


@dataclass(frozen=True)
class KinematicDecision:
    pattern: tuple[str, str] | None     # (channel, "bias" | "gain"), (attitude, AXIS_GAIN), UNISOLATED, None: healthy
    changed: bool
    statistic: float                    # max_i Ri / ηi
    estimate: float                     # β̂ of the isolated pattern: gyro bias (rad/s), gyro 1 − 1/k, attitude k − 1
    onset_sample: int | None
    confidence: float = 0.0             # 1 − R(second) / R(isolated): low when two patterns explain alike
    candidates: tuple = ()              # UNISOLATED: the two patterns that explain most, best first


@dataclass(frozen=True)
class KinematicSettings:
    """[detector.kinematic]: the kinematic sensor bank, off with a window of 0."""
    window_s: NonNegative = 0.0
    thresholds: tuple[Positive, ...] = ()  # ηi, one per PATTERNS entry (`ftc calibrate`; (): all 1, uncalibrated)
    persistence_s: Positive = 2.0
    isolation_confidence: Confidence = 0.0  # below it a certain fault is raised UNISOLATED


class KinematicBank:
    def __init__(self, period_s: float, window_samples: int, thresholds, persistence_samples: int,
                 isolation_confidence: float, hysteresis: float = 0.5, residual_limit: float = 3e-3,
                 pair_confidence: float = 0.5):
        """thresholds: ηi per PATTERNS entry (None: all 1, for calibration runs); residual_limit [rad]:
        the clip of one sample's residual (3e-3: ~4 × its RMS with IMU-grade noise, 7e-4);
        isolation_confidence: below it a certain fault is UNISOLATED (0: always the best pattern);
        pair_confidence: 1 − R(third) / R(second) from which two leaders of one axis isolate its gain."""
        if not (0.0 <= isolation_confidence < 1.0 and 0.0 < pair_confidence < 1.0):
            raise ValueError(f"kinematic bank: isolation_confidence must be in [0, 1) and pair_confidence in (0, 1), "
                             f"got {isolation_confidence}, {pair_confidence}")
        self.isolation_confidence, self.pair_confidence = float(isolation_confidence), float(pair_confidence)
        self.T = float(period_s)
        self.residual_limit = float(residual_limit)
        self.window = int(window_samples)
        self.eta = np.ones(len(PATTERNS)) if thresholds is None else np.asarray(thresholds, dtype=float)
        if self.eta.shape != (len(PATTERNS),) or np.any(self.eta <= 0) or self.window < 2:
            raise ValueError(f"kinematic bank: need {len(PATTERNS)} thresholds > 0 (one per {PATTERNS}) "
                             f"and a window of >= 2 samples; got {thresholds}, {window_samples}")
        self.persistence, self.hysteresis = int(persistence_samples), float(hysteresis)
        self._he = np.zeros((self.window, len(PATTERNS)))     # hᵀe and hᵀh of the last samples
        self._hh = np.zeros((self.window, len(PATTERNS)))
        self._nav = np.zeros((self.window, 8))     # g_jᵀe_nav (3), g_jᵀg_j (3), e_navᵀe_nav, 1 if usable
        self._previous: tuple | None = None        # a, ω, E, position, (R v_b, S) of the last usable sample
        self._missing = 0                        # samples missing since it (lost, or unusable)
        self.k = 0
        self.status: tuple[str, str] | None = None
        self._candidate: tuple[str, str] | None = None
        self._count, self._quiet, self._confidence = 0, 0, 0.0
        self._leaders: tuple = ()                # the two patterns that explain most, at the last detection
        self._present = 0                        # samples in a row with some pattern above threshold
        self.max_explained = np.zeros(len(PATTERNS))       # largest Ri so far (calibration: ηi = margin × it)
        self.rejected = 0                                  # samples skipped: not finite, E singular, or out of envelope

    def step(self, z: np.ndarray, lost: int = 0, position_ned_ft=None) -> KinematicDecision:
        """z: the sensed state (absolute, STATE_ORDER) at sample k; lost: samples that never arrived
        just before it (the bus's losses); position_ned_ft: (north, east, down) for the navigation
        rows (None: the axis pairs stay unsplit)."""
        a, w = np.asarray(z, float)[_ATT_INDEX], np.asarray(z, float)[_RATE_INDEX]
        E = kinematics_matrix(a[0], a[1])
        self._missing += int(lost)
        # a reading not finite, or |θ| near 90° (E singular: 1/cos θ, tan θ beyond 100 within ~0.6°
        # of vertical): the sample is missing, the residual bridges it from the last usable one
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(w)) and np.abs(E).max() < 100.0):
            self.rejected += 1
            self._missing += 1
            return KinematicDecision(self.status, False, 0.0, 0.0, None)
        p = None if position_ned_ft is None else np.asarray(position_ned_ft, dtype=float)
        v = np.asarray(z, float)[_VELOCITY_INDEX]
        nav = navigation_rates(a, v) if p is not None and np.all(np.isfinite(p)) and np.all(np.isfinite(v)) else None
        prev, self._previous = self._previous, (a, w, E, p, nav)
        missing, self._missing = self._missing, 0
        if prev is None or missing > MAX_BRIDGED_SAMPLES:
            return KinematicDecision(self.status, False, 0.0, 0.0, None)
        span = (missing + 1) * self.T                              # T, or the gap's length
        a0, w0, E0, p0, nav0 = prev
        da = a - a0
        da[2] = (da[2] + np.pi) % (2 * np.pi) - np.pi              # heading wraps
        # one sample's residual is clipped: a jump of a reading (a gain fault's (k − 1) x0 at its
        # onset, a glitch) would otherwise sit in the window for its whole length as a "bias"
        e = np.clip(da - 0.5 * span * (E0 @ w0 + E @ w), -self.residual_limit, self.residual_limit)
        # the regressors of one period, h: a residual over a gap of n periods is n h β, and it enters
        # the sums as n samples would, hᵀe and n hᵀh. Weighting it by its own span (n h) instead
        # made the weights jump at every gap, and the attitude noise, which telescopes through
        # Σ hᵀe while h varies smoothly, no longer cancelled (a sample lost every second: false
        # faults on 2 of 3 seeds)
        h = np.zeros((len(PATTERNS), 3))
        h[:3] = -0.5 * self.T * (E0 + E).T                          # gyro biases: the columns of E
        h[3:6] = -0.5 * self.T * (E0 * w0 + E * w).T                # gyro gains: the columns times the rate
        h[6:] = np.diag(0.5 * self.T * (E0 @ w0 + E @ w))            # attitude gains: the change the gyros say
        # outside the envelope (a departure: GTM case 2 tumbles) the trapezoid rule's error, ∝ T² ×
        # the angular acceleration, is no longer small against a sensor fault's residual
        if not in_envelope(a, w, (w - w0) / (missing + 1), self.T):
            self.rejected += 1
            return KinematicDecision(self.status, False, 0.0, 0.0, None)
        row = self.k % self.window
        periods = missing + 1
        self._he[row], self._hh[row] = h @ e, periods * np.einsum("ij,ij->i", h, h)
        self._nav[row] = 0.0
        if nav is not None and nav0 is not None:
            e_nav = p - p0 - 0.5 * span * (nav0[0] + nav[0])
            g = -0.5 * self.T * (nav0[1] + nav[1])                   # one period's, as h
            self._nav[row] = [*(g @ e_nav), *(periods * np.einsum("ij,ij->i", g, g)), e_nav @ e_nav / periods,
                              periods]
        self.k += 1
        he, hh = self._he.sum(axis=0), self._hh.sum(axis=0)
        explained = np.where(hh > 0, he ** 2 / np.where(hh > 0, hh, 1.0), 0.0)
        stats = explained / self.eta
        if self.k >= self.window:
            self.max_explained = np.maximum(self.max_explained, explained)
            return self._decide(stats, explained, he / np.where(hh > 0, hh, 1.0))
        return KinematicDecision(self.status, False, 0.0, 0.0, None)

    def _decide(self, stats: np.ndarray, explained: np.ndarray, beta: np.ndarray) -> KinematicDecision:
        """Detection on the normalised statistics, isolation on the explained power itself: a gain
        fault leaves some of its residual along the bias regressor too, whose nominal floor is far
        lower, so the largest Ri / ηi would name the bias."""
        best = float(stats.max())
        limit = self.hysteresis if self.status else 1.0
        raw = None
        if best > limit:
            i = int(np.argmax(np.where(stats > limit, explained, -1.0)))
            raw = PATTERNS[i]
            j, k = [int(n) for n in np.argsort(explained)[::-1] if n != i][:2]
            self._leaders = (PATTERNS[i], PATTERNS[j])
            self._confidence = _margin(explained[i], explained[j])
            vague = self.status is None or self.status[1] in (UNISOLATED[1], AXIS_GAIN)
            axis = AXIS_PAIRS.get(frozenset(self._leaders))
            pair_margin = _margin(explained[j], explained[k])
            if (self._confidence < self.isolation_confidence and axis is not None
                    and pair_margin >= self.pair_confidence and (vague or self.status in self._leaders)):
                # one axis's gain pair: the navigation rows name the sensor, else the axis (or the
                # pair's sensor already named) stands
                kept = self.status if self.status in self._leaders else (axis, AXIS_GAIN)
                raw, self._confidence = self._navigation_split(axis, beta) or kept, pair_margin
            elif self._confidence < self.isolation_confidence and vague:
                if self.status is not None and self.status[1] == AXIS_GAIN:
                    raw = self.status                    # an isolated axis is not sent back to UNISOLATED
                else:
                    raw = UNISOLATED
        if best < QUIET_LEVEL:
            self._quiet = self.k
        if raw == self._candidate:
            self._count += 1
        else:
            self._candidate, self._count = raw, 1
        self._present = self._present + 1 if raw is not None else 0
        # a fault is declared once some pattern has been above threshold for the persistence time,
        # whichever leads; a change of what is declared needs the new one to persist
        changed = raw != self.status and (self._count >= self.persistence
                                          or self.status is None and self._present >= self.persistence)
        if changed:
            self.status = raw
        estimated = _estimated_pattern(self.status)
        estimate = float(beta[PATTERNS.index(estimated)]) if estimated else 0.0
        return KinematicDecision(self.status, changed, best, estimate,
                                 self._quiet if changed and raw is not None else None,
                                 self._confidence if self.status else 0.0,
                                 self._leaders if self.status == UNISOLATED else ())

    def _navigation_split(self, angle: str, beta: np.ndarray) -> tuple[str, str] | None:
        """(angle, "gain") or (its gyro, "gain") from the navigation rows (module docstring), None
        while they cannot tell: too few usable samples, or β̂ within NAV_SIGNIFICANCE standard errors."""
        j = ATTITUDE.index(angle)
        sums = self._nav.sum(axis=0)
        gg, usable = sums[3 + j], sums[7]
        if usable < 2 or gg <= 0:
            return None
        beta_nav = sums[j] / gg
        standard_error = np.sqrt(2.0 * sums[6] / (3.0 * usable) / gg)
        beta_att = beta[PATTERNS.index((angle, "gain"))]
        if abs(beta_att) < NAV_SIGNIFICANCE * standard_error:
            return None
        return (angle, "gain") if beta_nav / beta_att > NAV_SPLIT_RATIO else (RATES[j], "gain")


def _estimated_pattern(status) -> tuple[str, str] | None:
    """The pattern whose β̂ a decision reports: the named one; for an axis, its attitude's gain."""
    if status is None or status == UNISOLATED:
        return None
    return (status[0], "gain") if status[1] == AXIS_GAIN else status


def _margin(larger: float, smaller: float) -> float:
    """1 − smaller / larger, in [0, 1]: how clearly one explained power leads another."""
    return float(np.clip(1.0 - smaller / larger, 0.0, 1.0)) if larger > 0 else 0.0


def kinematic_bank_for(cfg) -> KinematicBank | None:
    """The bank a detector configuration asks for (kinematic.window_s > 0), else None."""
    bank = cfg.kinematic
    if not bank.window_s > 0:
        return None
    return KinematicBank(cfg.period_s, cfg.samples(bank.window_s), bank.thresholds or None,
                         cfg.samples(bank.persistence_s), bank.isolation_confidence)
