"""The damage front (pure): one sampled model per damage hypothesis, tested on one-step innovations,
sees an abrupt structural change within a second or two (issue 28). The chapter-11 models
(core.py) stay behind it: they identify the damaged model (Â2, B̂2, f̂0) and confirm.

Each hypothesis c is a sampled model of the aircraft about the healthy trim, c = 0 the healthy one
and c = 1 … the damage cases of the operating point ("discretise, then linearise", (7.2.7)–(7.2.9),
of the damaged plant at the healthy trim; ftc_aircraft.operating_point.DamageModel):

    Δx(k+1) = A_c Δx(k) + B_c Δu(k) + G_c w(k) + f_c,    Δu(k): the measured surfaces held over [kT, (k+1)T)

w(k) is the body wind over the same interval as the air data measure it (`air_data`: the inertial
velocity less the air-relative one of the airspeed and the α, β vanes, the mean of the estimates at
the interval's ends, ftc_aircraft.air_data), G_c = ∂x(k+1)/∂w its columns (the operating point's
WIND_INPUTS). Its innovation r_c(k) = Δx(k+1) − A_c Δx(k) − B_c Δu(k) − G_c w(k) − f_c, on the
force and moment rows (u̇ ẇ q̇ v̇ ṙ ṗ: the kinematic rows θ, φ, ψ carry no evidence of an
aerodynamic change).

Turbulence is a wind: it moves the aerodynamic forces through the air-relative velocity, which
the inertial state does not give. Without the air data the healthy innovations on q̇, ṙ and ṗ are
3–6 × their still-air spread at σ = 1 ft/s and keep 0.97–0.98 of their value from one sample to
the next: a gust moves the moments as slowly as a damage does. With it the gust's part is
predicted: what is left is the vanes' noise (GTM AirData: α 0.031°, β 0.033°, airspeed 0.06 kt)
and the model's own error, within 10–30 % of the still-air spread (bench/damage_front_study.py
--noise-only: docs/results/studies/damage-front-noise.md). What stays coloured (q̇'s 0.8 from one
sample to the next, in still air too: the linearisation), a model of that noise calibrated on
nominal flight (ftc_stack.calibration.front_calibration) whitens: per row j an autoregression of
order p (`whiten_order`; `whitening` holds φ_i,j, lag i = 1 … p),

    e_c,j(k) = r_c,j(k) − Σ_i φ_i,j r_c,j(k − i),

so that a damage, a step in r, shows in e at its onset against the noise's unpredictable part.
The past r_c(k − i) are the innovations of
hypothesis c *since its change began*: the CUSUM below estimates that time (the sample after S_c
last left zero), and while S_c = 0 hypothesis c's past is the healthy one's. (Whitening each
hypothesis on its own past from the start of flight would test "damaged all along": its
innovations would then carry −d_c before the onset and jump at it exactly as the healthy ones
do, and the evidence of the onset would cancel.) With e_c taken as white and Gaussian with the
per-row spread σ_j of the healthy whitened innovations, the log-likelihood ratio of hypothesis c
against the healthy one is

    ℓ_c(k) = ½ Σ_j (e_0,j(k)² − e_c,j(k)²) / σ_j²

(without whitening, p = 0, e = r: the test as first built), and Page's CUSUM
S_c(k) = max(0, S_c(k−1) + ℓ_c(k) − ν) accumulates it. The drift ν takes up what the white-noise
reading leaves out: the whitening is an approximation and the linearisation error is coloured too.

The aircraft manoeuvres away from the trim the models are linearised about (a banked turn, a pitch
offset): the healthy innovations then carry a slowly varying mean, about 2 σ on q̇, ṙ and ṗ in the
campaign's turn. With `centre` that mean m_j, an exponentially weighted mean of r_0 (time constant
τ), is taken out of every hypothesis' innovation (r_c − m): the nominal model's own offset, which
no damage hypothesis explains. σ_j starts at the calibration's value and follows the ambient
turbulence as an exponentially weighted RMS of e_0 (time constant τ); m and σ are frozen from
the alarm on, so the damage they are testing cannot move its own yardstick.

A hypothesis whose S_c passes its threshold h_c raises the alarm; the case declared is the most
likely over the isolation window from the alarm, and its onset the sample after that case's S_c
last left zero. Two readings of "most likely" (`isolation`):

    "likelihood"  the largest Σ ℓ_c: each model exactly as linearised;
    "scaled"      the largest generalized likelihood ratio with the damage's size free: the healthy
                  innovation r_0 = α d_c + noise along the change d_c = r_0 − r_c that hypothesis
                  c predicts (whitened: d_c = e_0 − e_c, against e_0), α ≥ 0 fitted over the
                  window, GLR_c = (Σ d_c·e_0/σ²)² / (2 Σ d_c·d_c/σ²)
                  (0 for α < 0). A damage that the linearisation at the healthy trim gets in
                  direction but not in size (the aircraft leaves the trim within the window) is
                  still its own case, not the neighbour whose size happens to fit better.

Structural damage does not heal: the declaration is latched. A scheduled operating-point change
(§11.4.2 case III) swaps in the models of the new trim and inhibits the test while the trim moves
(`retarget`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ftc_aircraft.air_data import WIND_INPUTS
from ftc_aircraft.operating_point import OperatingPoint
from ftc_bus.ranges import Count, NonNegative, Positive

FORCE_MOMENT_STATES = ("u_b_ftps", "w_b_ftps", "q_radps", "v_b_ftps", "r_radps", "p_radps")
AFFECTED_INPUT_CHANGE = 0.1     # an input whose B column changes by more than this (relative) is "affected"


def interpolation(points_kts: tuple[float, ...], eas_kts: float) -> tuple[int, int, float]:
    """Linear interpolation in airspeed between calibrated points (ascending): the indices of the
    two points bracketing eas_kts and the weight of the second; ValueError outside them."""
    if not points_kts[0] <= eas_kts <= points_kts[-1]:
        raise ValueError(f"{eas_kts:g} kt is outside the calibrated speeds {list(points_kts)} kt: calibrate there")
    j = next(i for i, v in enumerate(points_kts) if v >= eas_kts)
    i = max(j - 1, 0)
    span = points_kts[j] - points_kts[i]
    return i, j, (eas_kts - points_kts[i]) / span if span > 0 else 0.0


@dataclass(frozen=True)
class FrontPoint:
    """The front's calibration at one speed of a schedule (ftc_stack/calibrations/gtm.toml)."""
    eas_kts: float
    sigma: tuple[float, ...]
    thresholds: tuple[float, ...]
    whitening: tuple[tuple[float, ...], ...] = ()


@dataclass(frozen=True)
class FrontSettings:
    """[detector.front]: the damage front. Without thresholds (one per damage model of the operating
    point, from `ftc calibrate`) it does not run."""
    thresholds: tuple[float, ...] = ()   # h_c per damage case, in the operating point's order
    sigma: tuple[float, ...] = ()        # σ_j of the healthy whitened innovations per row (FORCE_MOMENT_STATES)
    # φ_i,j of the innovations' autoregression, lag i = 1 … p, per row (calibrated; (): not whitened)
    whitening: tuple[tuple[float, ...], ...] = ()
    whiten_order: Count = 2              # p, the order `ftc calibrate` fits (0: it calibrates no whitening)
    air_data: bool = True                # predict the measured wind's part (G_c w; where the models have G_c)
    drift: NonNegative = 1.0             # ν (bench/damage_front_study.py, on its calibration flights)
    sigma_tau_s: Positive = 30.0         # τ of the running σ (and of the running mean)
    centre: bool = True                  # take the running mean of the healthy innovations out (docstring)
    isolation_s: Positive = 1.0          # the window after the alarm over which the case is chosen
    isolation: Literal["likelihood", "scaled"] = "scaled"   # how it is chosen (module docstring)
    settle_s: NonNegative = 20.0         # no test before this (the FCC's start-up transient)
    # a speed schedule (set by a scheduled calibration): a scheduled operating-point change takes
    # the σ, h_c and φ interpolated at its airspeed
    schedule: tuple[FrontPoint, ...] = ()

    def at_speed(self, eas_kts: float) -> "FrontPoint":
        """σ, h_c and φ interpolated at eas_kts from the schedule; ValueError outside it."""
        points = sorted(self.schedule, key=lambda p: p.eas_kts)
        i, j, w = interpolation(tuple(p.eas_kts for p in points), eas_kts)
        a, b = points[i], points[j]
        def mix(x, y):
            return tuple((1 - w) * u + w * v for u, v in zip(x, y))
        return FrontPoint(eas_kts, mix(a.sigma, b.sigma), mix(a.thresholds, b.thresholds),
                          tuple(mix(x, y) for x, y in zip(a.whitening, b.whitening)))


@dataclass(frozen=True)
class Hypothesis:
    case: int                 # 0: healthy
    name: str
    A: np.ndarray             # (n, n)
    B: np.ndarray             # (n, m) for the detector's inputs, then G's columns with air data
    f: np.ndarray             # (n,)
    affected_inputs: tuple[str, ...] = ()   # the inputs whose effectiveness it changes, most first
    columns: tuple[str, ...] = ()           # B's columns: the inputs, then WIND_INPUTS with air data


@dataclass
class FrontDecision:
    alarmed: bool                   # S_c > h_c for some c (the isolation window is running)
    alarm_raised: bool              # the alarm began at this sample
    declared: Hypothesis | None     # set from the sample the case is declared on (latched)
    changed: bool                   # the declaration happened at this sample
    onset_sample: int | None
    statistic: float                # max_c S_c / h_c (1: the threshold)
    likelihood: np.ndarray          # the isolation score over the window so far (per damage case)


def hypotheses(op: OperatingPoint, inputs: tuple[str, ...], A: np.ndarray | None = None,
               B_by_input: dict | None = None, f0: np.ndarray | None = None,
               damage_models=None, air_data: bool = True) -> list[Hypothesis]:
    """Healthy, then the operating point's damage models, restricted to `inputs` (default: the
    operating point's own trim; a scheduled change passes its A, B_by_input, f0, damage_models),
    with the wind's columns G_c after them when air_data and every model has them."""
    A = op.A if A is None else A
    by_input = op.B_by_input if B_by_input is None else B_by_input
    f0 = (op.f0 if op.f0 is not None else np.zeros(len(op.x0))) if f0 is None else f0
    models = op.damage_models if damage_models is None else damage_models
    with_wind = air_data and all(n in b for b in (by_input, *(d.B_by_input for d in models)) for n in WIND_INPUTS)
    columns = tuple(inputs) + (WIND_INPUTS if with_wind else ())
    B0 = np.column_stack([by_input[n] for n in columns])
    out = [Hypothesis(0, "healthy", A, B0, f0, (), columns)]
    m = len(inputs)
    for d in models:
        B = np.column_stack([d.B_by_input[n] for n in columns])
        change = np.linalg.norm(B[:, :m] - B0[:, :m], axis=0) / np.maximum(np.linalg.norm(B0[:, :m], axis=0), 1e-12)
        affected = sorted((-c, n) for n, c in zip(inputs, change) if c > AFFECTED_INPUT_CHANGE)
        out.append(Hypothesis(d.case, d.name, d.A, B, d.f, tuple(n for _c, n in affected), columns))
    return out


class DamageFront:
    def __init__(self, models: list[Hypothesis], settings: FrontSettings, period_s: float,
                 state_names: tuple[str, ...]):
        """models: healthy first (hypotheses()); ValueError for settings that do not fit them."""
        if len(settings.thresholds) != len(models) - 1 or min(settings.thresholds, default=0.0) <= 0:
            raise ValueError(f"detector.front.thresholds needs {len(models) - 1} positive values (one per damage "
                             f"case: {[m.name for m in models[1:]]}), got {list(settings.thresholds)}")
        if len(settings.sigma) != len(FORCE_MOMENT_STATES) or min(settings.sigma) <= 0:
            raise ValueError(f"detector.front.sigma needs {len(FORCE_MOMENT_STATES)} positive values "
                             f"({', '.join(FORCE_MOMENT_STATES)}), got {list(settings.sigma)}")
        if any(len(lag) != len(FORCE_MOMENT_STATES) for lag in settings.whitening):
            raise ValueError(f"detector.front.whitening needs, per lag, {len(FORCE_MOMENT_STATES)} values "
                             f"({', '.join(FORCE_MOMENT_STATES)}), got {[list(v) for v in settings.whitening]}")
        self.cfg = settings
        self.rows = [state_names.index(n) for n in FORCE_MOMENT_STATES]
        self.thresholds = np.asarray(settings.thresholds, dtype=float)
        self.variance = np.asarray(settings.sigma, dtype=float) ** 2
        self.whitening = np.asarray(settings.whitening, dtype=float).reshape(-1, len(FORCE_MOMENT_STATES))
        self.mean = np.zeros(len(FORCE_MOMENT_STATES))          # m, the healthy innovations' running mean
        self._alpha = period_s / settings.sigma_tau_s
        self._settle = int(round(settings.settle_s / period_s))
        self._isolation = max(1, int(round(settings.isolation_s / period_s)))
        self.k = 0
        self._inhibit_until = 0
        self._previous: tuple[np.ndarray, np.ndarray] | None = None
        self.centred = np.zeros(len(FORCE_MOMENT_STATES))      # r_0 − m of the last step judged
        self.innovation = np.zeros(len(FORCE_MOMENT_STATES))   # e_0, that whitened
        self.llr = np.zeros(len(models) - 1)                     # ℓ_c of the last step tested
        self.tested = False                                      # the last step ran the test (S_c moved)
        self.declared: Hypothesis | None = None
        self.onset_sample: int | None = None
        self.measures_wind = WIND_INPUTS[0] in models[0].columns    # step() takes the air data's wind
        self._use(models)

    def _use(self, models: list[Hypothesis]) -> None:
        """Test these models from a fresh start (S_c = 0, no alarm)."""
        self.models = models
        # [A_c B_c] and f_c on the judged rows: one product per sample predicts every hypothesis
        self._AB = np.stack([np.hstack([m.A, m.B])[self.rows] for m in models])
        self._f = np.stack([m.f[self.rows] for m in models])
        self.statistic = np.zeros(len(models) - 1)          # S_c
        # r_c(k − i), i = 1 … p, per hypothesis since its change began (the module docstring)
        self._past = np.zeros((len(self.whitening), len(models), len(FORCE_MOMENT_STATES)))
        self._left_zero = np.zeros(len(models) - 1, dtype=int)
        self._likelihood = np.zeros(len(models) - 1)                # Σ ℓ_c over the isolation window (likelihood)
        self._matched = np.zeros((2, len(models) - 1))              # Σ d_c·r_0/σ², Σ d_c·d_c/σ² (scaled)
        self.alarm_sample: int | None = None

    def retarget(self, models: list[Hypothesis], inhibit_samples: int,
                 calibration: FrontPoint | None = None) -> None:
        """The models of a new trim (a scheduled operating-point change), with its σ, h_c and φ
        when the calibration is speed-scheduled, and no test for the next inhibit_samples samples. A
        declared damage stays declared."""
        if self.declared is None:
            if calibration is not None:
                self.variance = np.asarray(calibration.sigma, dtype=float) ** 2
                self.thresholds = np.asarray(calibration.thresholds, dtype=float)
                self.whitening = np.asarray(calibration.whitening, dtype=float).reshape(self.whitening.shape)
            self._use(models)
        self._inhibit_until = max(self._inhibit_until, self.k + inhibit_samples)

    def innovations(self, dx_previous, du_previous, dx) -> np.ndarray:
        """r_c of every hypothesis (healthy first) on the force and moment rows, (hypotheses, rows)."""
        predicted = self._AB @ np.concatenate([dx_previous, du_previous]) + self._f
        return dx[self.rows] - predicted

    def whitened(self, r: np.ndarray) -> np.ndarray:
        """e_c(k) = r_c(k) − Σ_i φ_i r_c(k − i) of every hypothesis (the module docstring)."""
        return r - np.einsum("ij,icj->cj", self.whitening, self._past) if len(self.whitening) else r

    def _remember(self, r: np.ndarray) -> None:
        """Push r_c(k); a hypothesis whose change has not begun (S_c = 0) keeps the healthy past."""
        if len(self.whitening):
            self._past = np.roll(self._past, 1, axis=0)
            self._past[0] = r
            idle = np.concatenate([[False], self.statistic <= 0.0])
            self._past[:, idle] = self._past[:, :1]

    def log_likelihood_ratios(self, e: np.ndarray) -> np.ndarray:
        """ℓ_c per damage case from the (whitened) innovations e (healthy first)."""
        weights = 0.5 / self.variance
        return (e[0] ** 2) @ weights - (e[1:] ** 2) @ weights

    def step(self, dx: np.ndarray, du: np.ndarray, wind_ftps: np.ndarray | None = None) -> FrontDecision:
        """Δx(k), the Δu(k) held after it and the body wind w(k) over the same interval [ft/s] (the
        air data's, ftc_aircraft.air_data.interval_wind_ftps; used when the models measure it: then
        ValueError without it); judges the innovation of the step (k−1 → k)."""
        k, previous = self.k, self._previous
        self.k += 1
        self.tested = False
        du = np.asarray(du, dtype=float)
        if self.measures_wind:
            if wind_ftps is None:
                raise ValueError("the damage front predicts the wind's part: step() needs the air data's wind")
            du = np.concatenate([du, np.asarray(wind_ftps, dtype=float)])
        self._previous = (np.asarray(dx, dtype=float), du)
        if previous is None or self.declared is not None:
            return self._decision(False)
        r = self.innovations(*previous, dx) - self.mean
        e = self.whitened(r)
        llr, e0 = self.log_likelihood_ratios(e), e[0]
        self.centred, self.innovation = r[0], e0
        if self.alarm_sample is None:
            self.variance = (1.0 - self._alpha) * self.variance + self._alpha * e0 ** 2
            if self.cfg.centre:
                self.mean += self._alpha * r[0]
        if k < self._settle or k < self._inhibit_until:
            self._remember(r)
            return self._decision(False)
        self.llr, self.tested = llr, True
        s = self.statistic + llr - self.cfg.drift
        self._left_zero[s <= 0] = k + 1
        self.statistic = np.maximum(s, 0.0)
        self._remember(r)
        raised = self.alarm_sample is None and bool(np.any(self.statistic > self.thresholds))
        if raised:
            self.alarm_sample = k
        if self.alarm_sample is None:
            return self._decision(False)
        self._likelihood += llr
        change = e0 - e[1:]                                         # d_c
        self._matched += [(change * e0 / self.variance).sum(axis=1), (change ** 2 / self.variance).sum(axis=1)]
        if k - self.alarm_sample + 1 < self._isolation:
            return self._decision(False, raised)
        best = int(np.argmax(self.isolation_score()))
        self.declared, self.onset_sample = self.models[best + 1], int(self._left_zero[best])
        return self._decision(True, raised)

    def isolation_score(self) -> np.ndarray:
        """Per damage case, over the isolation window so far: Σ ℓ_c, or GLR_c (module docstring)."""
        if self.cfg.isolation == "likelihood":
            return self._likelihood.copy()
        along, size = self._matched
        return np.where(along > 0, along ** 2 / (2 * np.maximum(size, 1e-300)), 0.0)

    def leading(self, count: int = 2) -> list[Hypothesis]:
        """The most likely damage cases so far in the isolation window (the largest S_c before it)."""
        score = self.isolation_score() if self.alarm_sample is not None else self.statistic
        return [self.models[1 + i] for i in np.argsort(-score)[:count]]

    def _decision(self, changed: bool, raised: bool = False) -> FrontDecision:
        alarmed = self.alarm_sample is not None
        return FrontDecision(alarmed, raised, self.declared, changed, self.onset_sample,
                             float(np.max(self.statistic / self.thresholds)),
                             self.isolation_score() if alarmed else np.zeros_like(self._likelihood))


def front_for(op: OperatingPoint, settings: FrontSettings, inputs: tuple[str, ...], period_s: float
              ) -> DamageFront | None:
    """The front on the operating point's damage models; None without thresholds or without models."""
    if not settings.thresholds or not op.damage_models:
        return None
    return DamageFront(hypotheses(op, inputs, air_data=settings.air_data), settings, period_s, op.state_names)
