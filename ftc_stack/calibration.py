"""Detector calibration from nominal flight: the [detector] table's scales and thresholds, measured
the way the detector node sees the flight (decision layer of the detector issue).

The scenario is flown offline through the MAVLink codec with its damage and its actuator and sensor
faults removed; its sensor noise and its wind and turbulence stay (they are the nominal flight the
thresholds must tolerate). Each state x(k) is paired with the surface positions reported at k + 1
(what the plant held over [kT, (k+1)T)), as the node does. Then
- state_scale, input_scale: the RMS of the high-passed Δx, Δu after the settling time, i.e. the
  nominal amplitudes that scale the residuals and the regressors (DetectorConfig);
- damage.healthy_threshold η1, damage.damaged_threshold η2: margin × the given quantile (1 = the largest value)
  of the statistics J1, J2 after settling, with the detector run on those scales;
- kinematic.thresholds (with a kinematic bank configured): margin × the largest explained power Ri
  of each pattern (detector_service/kinematic_bank.py) over the flights;
- effectiveness.baseline (with effectiveness.ratio set): per watched surface the mean of its
  least-squares effectiveness b̂ / b_nominal over the flights (detector_service/effectiveness.py),
  and its smallest value as a fraction of that mean (the margin the declaration ratio has);
- output_sensor.threshold (with output_sensor.channel set): margin × the largest R = P_bias-free −
  P_total of the §12.2.2.2 check over the flights (detector_service/output_sensor.py);
- front.sigma, front.thresholds (on a plant with damage models): the RMS of the healthy model's
  one-step innovations (less their running mean) per force and moment row over the flights at the
  first turbulence level, then
  margin × the largest CUSUM S_c of each damage case over every flight (at least margin × 1: a
  hypothesis never favoured in nominal flight still needs evidence; detector_service/hypothesis_bank.py).
  `turbulence` flies every seed again at each listed σ [ft/s]: the front must hold in rough air too.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from detector_service import hypothesis_bank
from detector_service.core import HighPass
from detector_service.kinematic_bank import PATTERNS
from detector_service.system import DetectorSystem
from ftc_bus.errors import ConfigError
from ftc_stack import offline
from ftc_stack.scenario import Scenario
from plant_service.trim import model_for, operating_point


@dataclasses.dataclass
class Calibration:
    state_scale: tuple[float, ...]
    input_scale: tuple[float, ...]
    healthy_threshold: float
    damaged_threshold: float
    healthy_statistic: np.ndarray      # J1, J2 of the nominal flight, after settling
    damaged_statistic: np.ndarray
    kinematic_thresholds: tuple[float, ...] = ()
    effectiveness_baseline: tuple[float, ...] = ()
    effectiveness_lowest: tuple[float, ...] = ()      # the smallest b̂ / (b_nominal · baseline) seen
    output_sensor_threshold: float = 0.0               # 0: no output-sensor check configured
    front_sigma: tuple[float, ...] = ()                # () : no damage front (no damage models)
    front_thresholds: tuple[float, ...] = ()
    front_whitening: tuple[tuple[float, ...], ...] = ()

    def toml(self) -> str:
        """The measured values as a calibration file (ftc_stack/calibrations/<name>.toml): the shared
        scales at the top, each detector's thresholds in its own table."""
        def numbers(values):
            return "[" + ", ".join(f"{v:.4g}" for v in values) + "]"
        return (f"state_scale = {numbers(self.state_scale)}\ninput_scale = {numbers(self.input_scale)}\n"
                f"\n[damage]\nhealthy_threshold = {self.healthy_threshold:.4g}\n"
                f"damaged_threshold = {self.damaged_threshold:.4g}\n"
                + (f"\n[kinematic]\nthresholds = {numbers(self.kinematic_thresholds)}\n"
                   if self.kinematic_thresholds else "")
                + (f"\n[effectiveness]\nbaseline = {numbers(self.effectiveness_baseline)}   # lowest in nominal "
                   f"flight: {numbers(self.effectiveness_lowest)} of it\n" if self.effectiveness_baseline else "")
                + (f"\n[output_sensor]\nthreshold = {self.output_sensor_threshold:.4g}\n"
                   if self.output_sensor_threshold else "")
                + (f"\n[front]\nsigma = {numbers(self.front_sigma)}\nthresholds = {numbers(self.front_thresholds)}\n"
                   + (f"whitening = [{', '.join(numbers(lag) for lag in self.front_whitening)}]\n"
                      if self.front_whitening else "") if self.front_thresholds else ""))


def nominal(sc: Scenario) -> Scenario:
    """The scenario without damage and without actuator or sensor faults (wind and noise kept)."""
    return dataclasses.replace(sc, damage=(), faults=tuple(f for f in sc.faults if f.kind == "wind"))


def with_turbulence(sc: Scenario, sigma_ftps: float) -> Scenario:
    """The scenario with its wind entries' turbulence at σ on every axis [ft/s]."""
    winds = {"sigma_u_ftps": sigma_ftps, "sigma_v_ftps": sigma_ftps, "sigma_w_ftps": sigma_ftps}
    return dataclasses.replace(sc, faults=tuple(
        dataclasses.replace(f, fault=dataclasses.replace(f.fault, **winds)) if f.kind == "wind" else f
        for f in sc.faults))


@dataclasses.dataclass
class NominalFlight:
    """A flight as the detector node sees it: each state x(k) with the detector inputs the plant
    held over [kT, (k+1)T) (reported at k + 1) and the air data's body wind over that interval, and
    every state with its sensed position."""

    x: np.ndarray                  # x(k), k = 0 … N − 2 (STATE_ORDER)
    u: np.ndarray                  # the detector inputs held after each
    states: np.ndarray             # every sampled state
    position_ned_ft: np.ndarray
    period_s: float
    wind_ftps: np.ndarray          # the body wind over each interval after x(k) (air_data.interval_wind_ftps)

    def perturbations(self, system: DetectorSystem) -> tuple[np.ndarray, np.ndarray]:
        """Δx(k), Δu(k) about the detector's trim (its x0, u0)."""
        return self.x - system.trim.x0, self.u - system.damage.u0

    def front_steps(self, op, inputs) -> zip:
        """(Δx(k), Δu(k), w(k)) about the operating point's trim: what DamageFront.step takes."""
        return zip(self.x - op.x0, self.u - op.input_columns(inputs)[1], self.wind_ftps)

    def run(self, system: DetectorSystem):
        """Every sample through the detector system, as the node steps it: yields (SampleOutput,
        KinematicDecision or None) per judged sample."""
        for k, (x, u) in enumerate(zip(self.x, self.u)):
            yield (system.step(k * self.period_s, x, u, self.wind_ftps[k]),
                   system.step_kinematic(self.states[k], 0, tuple(self.position_ned_ft[k])))


def flight(sc: Scenario) -> NominalFlight:
    """The scenario flown offline through the codec, without the detector (nominal(): no faults)."""
    run = offline.run(sc, detector=False)
    u = np.column_stack([run.surfaces[n][1:] for n in sc.detector.inputs])
    wind = 0.5 * (run.body_wind_ftps[:-1] + run.body_wind_ftps[1:])     # air_data.interval_wind_ftps
    return NominalFlight(run.x[:-1], u, run.x, run.position_ned_ft, sc.period_s, wind)


def calibrate(sc: Scenario, margin: float = 2.0, quantile: float = 1.0, rescale: bool = True,
              seeds: tuple[int, ...] = (), turbulence: tuple[float, ...] = ()) -> Calibration:
    """rescale=False keeps the scenario's scales and calibrates the thresholds only. seeds: fly the
    nominal flight once per seed (noise and turbulence realizations) and calibrate on all of them
    (default: the scenario's seed): the statistics' tails differ between realizations. turbulence:
    σ [ft/s] to fly each seed at (default: the scenario's); the damage front's only (the module
    docstring); the other detectors calibrate on the first level's flights."""
    if not margin > 0 or not 0 < quantile <= 1:
        raise ConfigError(f"margin must be > 0 and quantile in (0, 1], got {margin}, {quantile}")
    cfg = sc.detector
    settle = cfg.settle_samples(cfg.damage.settle_s)
    if sc.samples <= settle + 1:
        raise ConfigError(f"a {sc.duration_s} s flight is not longer than the detector's settling time "
                         f"{cfg.damage.settle_s} s")
    if any(not v >= 0 for v in turbulence):
        raise ConfigError(f"turbulence σ must be >= 0 ft/s, got {list(turbulence)}")
    if turbulence and not any(f.kind == "wind" for f in sc.faults):
        raise ConfigError("turbulence levels need a [[faults]] kind = \"wind\" entry in the scenario to set σ on")
    op = operating_point(model_for(sc.plant_config()))
    seeded = [nominal(dataclasses.replace(sc, seed=seed)) for seed in (seeds or (sc.seed,))]
    levels = [[with_turbulence(s, sigma) for s in seeded] for sigma in turbulence] or [seeded]
    by_level = [[flight(s) for s in level] for level in levels]
    flights = by_level[0]
    if rescale:
        filtered = []
        for f in flights:
            dx, du = f.perturbations(DetectorSystem(op, cfg))
            hp = HighPass(cfg.damage.highpass_s, cfg.period_s, dx.shape[1] + du.shape[1])
            filtered.append(np.array([hp.step(np.concatenate(pair)) for pair in zip(dx, du)])[settle:])
        amplitude = np.maximum(np.sqrt(np.mean(np.vstack(filtered) ** 2, axis=0)), 1e-9)
        n = flights[0].x.shape[1]
        cfg = dataclasses.replace(cfg, state_scale=tuple(amplitude[:n].tolist()),
                                  input_scale=tuple(amplitude[n:].tolist()))
    unbounded = float("inf")                           # no decision, no cap on the coupling CUSUM
    measuring = cfg.with_settings(damage={"healthy_threshold": unbounded, "damaged_threshold": unbounded},
                                  effectiveness={"baseline": ()}, kinematic={"thresholds": ()},
                                  output_sensor={"threshold": unbounded})
    stats, fractions = [], []
    kinematic = np.zeros(len(PATTERNS))
    output_largest = 0.0
    for f in flights:
        system = DetectorSystem(op, measuring)
        flown = []
        for sample, _kinematic in f.run(system):
            d = sample.damage.decision
            flown.append((d.healthy_statistic, d.damaged_statistic))
            if sample.output is not None:           # R is 0 until the settling time and a full window
                output_largest = max(output_largest, sample.output.explained)
            effectiveness = system.damage.effectiveness
            if effectiveness is not None and effectiveness.full:
                fractions.append(list(effectiveness.fraction.values()))
        if system.kinematic is not None:
            kinematic = np.maximum(kinematic, system.kinematic.max_explained)
        stats.append(np.array(flown)[settle:])
    stats = np.vstack(stats)
    fractions = np.array(fractions)
    fractions = fractions[np.all(np.isfinite(fractions), axis=1)] if len(fractions) else fractions
    baseline = fractions.mean(axis=0) if len(fractions) else np.array([])
    lowest = fractions.min(axis=0) / baseline if len(fractions) else np.array([])
    eta = margin * np.quantile(stats, quantile, axis=0)
    kinematic_thresholds = tuple(float(margin * max(v, 1e-12)) for v in kinematic) if cfg.kinematic.window_s > 0 else ()
    sigma, thresholds, whitening = front_calibration(op, cfg, by_level, margin)
    return Calibration(tuple(cfg.state_scale), tuple(cfg.input_scale), float(eta[0]), float(eta[1]),
                       stats[:, 0], stats[:, 1], kinematic_thresholds, tuple(baseline.tolist()), tuple(lowest.tolist()),
                       margin * max(output_largest, 1e-12) if cfg.output_sensor.channel else 0.0, sigma, thresholds,
                       whitening)


def front_calibration(op, cfg, by_level: list[list[NominalFlight]], margin: float) -> tuple[tuple, tuple, tuple]:
    """The damage front's σ, h_c and whitening φ (the module docstring); () without damage models."""
    if not op.damage_models:
        return (), (), ()
    models = hypothesis_bank.hypotheses(op, tuple(cfg.inputs), air_data=cfg.front.air_data)
    settle = cfg.samples(cfg.front.settle_s)
    unbounded = (float("inf"),) * (len(models) - 1)
    rows = len(hypothesis_bank.FORCE_MOMENT_STATES)

    def fly(f: NominalFlight, sigma, whitening, attribute: str) -> np.ndarray:
        """The front's `attribute` at every sample after settling, thresholds off."""
        front = hypothesis_bank.DamageFront(
            models, dataclasses.replace(cfg.front, thresholds=unbounded, sigma=sigma, whitening=whitening),
            cfg.period_s, op.state_names)
        record = []
        for k, step in enumerate(f.front_steps(op, cfg.inputs)):
            front.step(*step)
            if k >= settle:
                record.append(getattr(front, attribute).copy())
        return np.array(record)

    whitening = autoregression([fly(f, (1.0,) * rows, (), "centred") for f in by_level[0]], cfg.front.whiten_order)
    sigma = tuple(np.sqrt(np.mean(np.vstack([fly(f, (1.0,) * rows, whitening, "innovation") ** 2
                                             for f in by_level[0]]), axis=0)).tolist())
    peaks = [fly(f, sigma, whitening, "statistic").max(axis=0) for level in by_level for f in level]
    largest = np.max(peaks, axis=0)
    return sigma, tuple((margin * np.maximum(largest, 1.0)).tolist()), whitening


def autoregression(flights: list[np.ndarray], order: int) -> tuple[tuple[float, ...], ...]:
    """Per column, the least-squares AR(order) coefficients φ_i (lag i = 1 … order) of the series
    (one array of samples × columns per flight, fitted together): r(k) ≈ Σ_i φ_i r(k − i)."""
    if order == 0:
        return ()
    columns = flights[0].shape[1]
    phi = np.zeros((order, columns))
    for j in range(columns):
        lagged = [np.column_stack([f[order - i:len(f) - i, j] for i in range(1, order + 1)]) for f in flights]
        phi[:, j] = np.linalg.lstsq(np.vstack(lagged), np.concatenate([f[order:, j] for f in flights]),
                                    rcond=None)[0]
    return tuple(tuple(float(v) for v in lag) for lag in phi)
