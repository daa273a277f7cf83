"""The flight-control law around the MRAC core (pure, no I/O): which surfaces it drives, which
outputs it tracks, the whole-sample loop delay it designs for, surface limits, and the autothrottle.

Design model (from the operating-point file only; the FCC never sees the plant model):
    A, the columns of B for the configured inputs (op.B_by_input), C from the configured outputs
    (any linear combination of states, §2.1), then ρ − 1 samples of command delay appended
    (design.with_input_delay), so the interactor is diag{z^{ρ−1}(z + ai)} and the delayed commands
    Δu(k−1), …, Δu(k−ρ+1) (as sent, after the limits) are part of the regressor ω.
    With adapt_delay_gains = false their gains stay at the design values: adapting them lets the
    law try to invert the unmodelled 5 Hz servos, which on the realistic GTM started a 3-4 Hz
    aileron limit cycle about 6 s after the wing-tip loss (the FCC issue's study in the README);
    damage changes those entries of Θ* only through C·A·B-like products (a small error).
Adaptation weights (`adaptation_weights`, the stack's, not the dissertation's): Γζ, a weight in (0, 1]
per state on the adaptation of that state's row of Θ ((7.3.23), mrac.DiscreteMRAC._update). In ft/s the
velocities dominate ζᵀζ, and with a periodic reference their gains drift in directions the
error hardly sees: on the realistic GTM the elevator's gain on Δw reached 4.4 × its design value by
120 s, and a 0.8 Hz pitch burst followed (README, "The FCC on the nonlinear GTM").
Control law (`law`): "discrete" is the chapter-7 MRAC (fcc_service.mrac, the default); "continuous"
is the chapter-3/4 continuous-time law (fcc_service.ct_mrac), designed on the continuous model behind
the sampled one (ct_mrac.from_sampled) and run digitally; it has no whole-sample delay model, so
interactor_degree and the delayed commands do not apply to it. "sensor" is chapter 6's
sensor-uncertainty compensating law (fcc_service.sensor_mrac), designed and run the same way; its
outputs must be measured states (θ, ψ, φ), and Δx enters as the sensors' Δz. "piecewise" is
chapter 10's output-feedback law for a piecewise-linear plant (fcc_service.piecewise_mrac): one
mode per operating point of the flight (the design's, then each scheduled change's, designed on the
linearisation the operating-point file carries for it), the mode in effect being the one whose trim
airspeed is nearest the scheduled trim's (move_trim). "disturbance" is chapter 9's adaptive
disturbance rejection: the chapter-3/4 law with the known signals of the disturbance model in its
regressor (fcc_service.ct_mrac, disturbance_freqs_radps), configured by its own table so that a
campaign can fly it next to the chapter-4 law. "inverse" is chapter 8's output-feedback law with an
adaptive inverse of the actuator nonlinearity (fcc_service.inverse_mrac; the GTM plant's
`dead_zone_deg`), its command being the nonlinearity's input about trim.
Re-engagement (not in the dissertation; the stack's choice): after a gap in the samples (the FCC
restarted, the plant flew its safe hold) the reference model restarts from the measured output
(DiscreteMRAC.reengage) and the reference fades from that output to the scheduled one,
    r(k) = r_sched(k) + (dc·y(k0) − r_sched(k0))·exp(−(k − k0)T/τ),   τ = reengage_fade_s,
dc the reference model's DC gain correction (so that ym stays at y(k0) at first). A step back onto
the schedule (τ = 0) asks Wm = 1/z for the whole drift in one sample: after 4.6 s of safe hold on
the linear GTM that saturated both surfaces and left them chattering between their limits for the
rest of the flight (tests/test_fcc_operator.py).
Heading through the bank (not in the dissertation; a conventional outer loop, on for both the adaptive
and the fixed-gain law): the bank channel's reference gets the heading channel's tracking error,
    r_φ(k) = r_φ,sched(k) − kψ eψ(k−1) − kI Σ eψ T,    eψ = yψ − ymψ (the previous sample's),
added to r after the DC-gain scaling of reference_unit_dc_gain (so with aφ = −0.3 the bank
reference model's output settles (kψ eψ + …)/(1 + aφ) = 1.43 kψ eψ away), so that when the yaw
channel loses its authority (the rudder gone) the heading is still flown by turning; with the rudder
working the adaptive law keeps eψ near 0.003° and the loop adds < 0.01° of bank. The `flight` configuration uses kψ
alone: with kI = 0.5/s the fixed-gain law's steady heading error after the damage wound the integral up (33°
of bank after the elevator loss, a departure after
the stabilizer loss). The heading and bank channels are the outputs that contain psi_rad and phi_rad
(each in exactly one).
Autothrottle (not in the dissertation; a plain speed hold so that Kp stays near its design value):
    throttle = trim + kp·(V0 − V) + ki·Σ(V0 − V)·T, clipped to [0, 1], V the measured airspeed in ft/s,
    V0 the trim airspeed; with kp = ki = 0 the throttle stays at trim.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ftc_bus.ranges import NonNegative
from fcc_service import ct_mrac, design
from ftc_aircraft import conditions
from ftc_aircraft.conditions import output_matrix
from fcc_service.ct_mrac import ContinuousMRAC, ContinuousMracConfig
from fcc_service.inverse_mrac import InverseCompensatingMRAC, InverseMracConfig
from fcc_service.law import ContinuousTimeLaw, ControlLaw, MracStep
from fcc_service.mrac import DiscreteMRAC, MracConfig
from fcc_service.piecewise_mrac import PiecewiseConfig, PiecewiseMRAC
from fcc_service.sensor_mrac import SensorCompensatingMRAC, SensorMracConfig
from ftc_aircraft.operating_point import OperatingPoint


@dataclass(frozen=True)
class LoopConfig:
    """What the FCC closes the loop on ([fcc] fields besides MracConfig's)."""

    inputs: tuple[str, ...] = ()               # surfaces the MRAC drives; (): the operating point's
    outputs: tuple[str, ...] = ()              # "theta_rad + 0.5*q_radps", one per input; (): the op's C
    adapt_delay_gains: bool = True             # False: the gains on Δu(k−1)… stay at their design values
    reference_unit_dc_gain: bool = False       # True: r enters as ξm(1) r = (1 + ai) r, so ym settles at r
    reengage_fade_s: NonNegative = 1.0         # τ of the reference's fade back after a gap; 0: a step
    autothrottle_kp_per_ftps: NonNegative = 0.0  # throttle fraction per ft/s of airspeed error
    autothrottle_ki_per_ft: NonNegative = 0.0  # throttle fraction per ft of integrated airspeed error
    heading_to_bank_kp: NonNegative = 0.0      # rad of bank reference per rad of heading-channel error
    heading_to_bank_ki_per_s: NonNegative = 0.0  # rad of bank reference per rad·s of integrated heading error
    adaptation_weights: tuple[tuple[str, float], ...] = ()   # (state name, Γζ weight in (0, 1]); others 1
    law: str = "discrete"                      # "discrete" (ch. 7), "continuous" (3-5), "sensor" (6),
    #                                            "piecewise" (10), "disturbance" (9), "inverse" (8)
    continuous: ContinuousMracConfig = ContinuousMracConfig()   # [fcc.continuous], for law = "continuous"
    sensor: SensorMracConfig = SensorMracConfig()               # [fcc.sensor], for law = "sensor"
    piecewise: PiecewiseConfig = PiecewiseConfig()              # [fcc.piecewise] (+ [fcc.continuous])
    disturbance: ContinuousMracConfig = ct_mrac.DISTURBANCE_REJECTION   # [fcc.disturbance], for law = "disturbance"
    inverse: InverseMracConfig = InverseMracConfig()                     # [fcc.inverse], for law = "inverse"


LAWS = ("discrete", "continuous", "sensor", "piecewise", "disturbance", "inverse")
CONTINUOUS_LAWS = ("continuous", "sensor", "piecewise", "disturbance", "inverse")   # designed on from_sampled's model


@dataclass
class ControlStep:
    commands: dict                             # input name -> value sent (deg, throttle fraction)
    mrac: MracStep
    y: np.ndarray                              # outputs C x (absolute)
    ym: np.ndarray                             # reference-model outputs (absolute)
    saturated: bool


class FlightController:
    def __init__(self, op: OperatingPoint, loop: LoopConfig | None = None, mrac: MracConfig | None = None):
        loop, mrac = loop or LoopConfig(), mrac or MracConfig()
        self.period_s = float(op.period_s)
        self.input_names = tuple(loop.inputs or op.input_names)
        try:
            B, self.u0 = op.input_columns(self.input_names)
        except ValueError as exc:
            raise design.DesignError(f"fcc.inputs: {exc}") from exc
        self.trim_command = dict(op.trim_command)   # inputs the FCC does not drive stay here
        self.x0 = op.x0.copy()
        A = op.A.copy()
        self.C = output_matrix("; ".join(loop.outputs), op.state_names) if loop.outputs else op.C.copy()
        self.y0 = self.C @ self.x0                               # outputs at trim
        self._mode_airspeeds_ftps: tuple[float, ...] = ()
        self.mrac: ControlLaw
        if loop.law in CONTINUOUS_LAWS:
            self.delay_samples = 0
            self.mrac = continuous = _continuous_law(A, B, self.C, self.period_s, loop, op, self.input_names)
            if loop.law == "piecewise":
                self._mode_airspeeds_ftps = tuple(op.airspeed_ftps(x0) for x0 in [op.x0, *(c.x0 for c in op.schedule)])
            # Wm(0) = 1/∏ ai^ρi: scaled by ai^ρi, ym settles at r's level
            dc = np.array([a ** d for a, d in zip(continuous.a, continuous.degrees)])
        elif loop.law == "discrete":
            self.delay_samples = mrac.interactor_degree - 1
            Ad, Bd, Cd = design.with_input_delay(A, B, self.C, self.delay_samples)
            kp = conditions.high_frequency_gain(Ad, Bd, Cd, mrac.interactor_degree)
            n, m = A.shape[0], len(self.input_names)
            held = () if loop.adapt_delay_gains else tuple(range(n, n + self.delay_samples * m))
            weights = _row_weights(loop.adaptation_weights, op.state_names, Ad.shape[0] + m + 1)
            self.mrac = DiscreteMRAC(Ad, Bd, Cd, conditions.leading_minor_signs(kp), mrac, held_rows=held,
                                     row_weights=weights)
            # Wm(1) = 1/(1 + ai): with ai ≠ 0 the reference model's DC gain is not one (MracConfig.a)
            dc = 1.0 + np.asarray(mrac.a)
        else:
            raise design.DesignError(f"fcc.law: expected one of {list(LAWS)}, got {loop.law!r}")
        if loop.adaptation_weights and loop.law != "discrete":
            raise design.DesignError(f"fcc.adaptation_weights: only the discrete law has them, not {loop.law!r}")
        self.reference_gain = dc if loop.reference_unit_dc_gain else None
        self._holding_dc = np.asarray(dc, dtype=float)    # r = dc·Δy holds ym at Δy
        self.reengage_fade_s = float(loop.reengage_fade_s)
        self._fade: tuple | None = None                    # (offset, samples since re-engaging) while fading
        limits = op.design.surface_limits_deg
        self.lower = np.array([limits.get(n, [-np.inf, np.inf])[0] for n in self.input_names])
        self.upper = np.array([limits.get(n, [-np.inf, np.inf])[1] for n in self.input_names])
        self._delayed = [np.zeros(len(self.input_names)) for _ in range(self.delay_samples)]  # Δu(k−1) first
        self.autothrottle = (loop.autothrottle_kp_per_ftps, loop.autothrottle_ki_per_ft)
        if min(self.autothrottle) < 0:
            raise design.DesignError(f"autothrottle gains must be >= 0, got {self.autothrottle}")
        self.airspeed0_ftps = op.airspeed_ftps()
        self._speed_integral_ft = 0.0
        self.heading_to_bank = (loop.heading_to_bank_kp, loop.heading_to_bank_ki_per_s)
        self._heading_channels = (_heading_and_bank_channels(self.heading_to_bank, self.C, op.state_names)
                                  if any(self.heading_to_bank) else None)
        self._heading_error = (0.0, 0.0)          # eψ(k−1) (rad), Σ eψ T (rad·s)
        self.bank_from_heading_rad = 0.0          # the loop's last correction of the bank reference
        self.saturated_samples = 0

    def step(self, x: np.ndarray, r: np.ndarray, airspeed_ftps: float | None = None) -> ControlStep:
        """One sample: the measured state x (absolute, dissertation order), r(k) in; commands out."""
        dx = np.asarray(x, dtype=float) - self.x0
        if self.reference_gain is not None:
            r = self.reference_gain * np.asarray(r, dtype=float)
        r = self._faded(np.asarray(r, dtype=float), dx)
        if self._heading_channels is not None:
            r = self._bank_from_heading(r)
        step = self.mrac.step(np.concatenate([dx, *self._delayed]), r)
        if self._heading_channels is not None:
            e_psi = float(step.e[self._heading_channels[0]])
            self._heading_error = (e_psi, self._heading_error[1] + e_psi * self.period_s)
        u = self.u0 + step.du
        u_sent = np.clip(u, self.lower, self.upper)
        saturated = bool(np.any(u_sent != u))
        self.saturated_samples += saturated
        if self._delayed:
            self._delayed = [u_sent - self.u0] + self._delayed[:-1]
        commands = {**self.trim_command, **dict(zip(self.input_names, map(float, u_sent)))}
        if any(self.autothrottle) and airspeed_ftps is not None and "throttle_frac" not in self.input_names:
            commands["throttle_frac"] = self._throttle(airspeed_ftps)
        return ControlStep(commands, step, self.C @ np.asarray(x, dtype=float), self.y0 + step.ym, saturated)

    def reengage(self, x: np.ndarray, applied: dict) -> None:
        """Take control back after a gap (DiscreteMRAC.reengage): `applied` are the surface
        positions the plant reports (what it held meanwhile, e.g. trim in its safe hold); they
        stand for every delayed command in the regressor."""
        dx = np.asarray(x, dtype=float) - self.x0
        self.mrac.reengage(self.C @ dx)
        held = np.array([applied[n] for n in self.input_names]) - self.u0
        self._delayed = [held.copy() for _ in self._delayed]
        self._fade = (None, 0) if self.reengage_fade_s > 0 else None

    def _faded(self, r: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """The reference after a re-engagement (module docstring): the offset is taken at the first
        sample, and dropped once it has decayed by e^-12 (below float32 resolution of any angle)."""
        if self._fade is None:
            return r
        offset, n = self._fade
        if offset is None:
            offset = self._holding_dc * (self.C @ dx) - r
        decay = np.exp(-n * self.period_s / self.reengage_fade_s)
        self._fade = (offset, n + 1) if decay > np.exp(-12.0) else None
        return r + offset * decay

    def move_trim(self, x0: np.ndarray, trim_command: dict, airspeed_ftps: float) -> None:
        """A scheduled operating-point change (ftc_aircraft.operating_point.OperatingSchedule, §11.4.2 case III):
        perturbations are taken about the new trim from now on, the autothrottle holds its airspeed,
        the delayed commands in the regressor are re-expressed about it; the adaptive parameters go
        on from where they are (the text is silent on how (x0, u0) is switched)."""
        u0 = np.array([trim_command.get(n, u) for n, u in zip(self.input_names, self.u0)])
        self._delayed = [d + (self.u0 - u0) for d in self._delayed]
        self.x0, self.u0 = np.asarray(x0, dtype=float), u0
        self.trim_command = {**self.trim_command, **trim_command}
        self.y0 = self.C @ self.x0
        self.airspeed0_ftps = float(airspeed_ftps)
        if self._mode_airspeeds_ftps:            # chapter 10's χ: the nearest operating point
            self.mrac.set_mode(int(np.argmin(np.abs(np.array(self._mode_airspeeds_ftps) - airspeed_ftps))))

    def _bank_from_heading(self, r: np.ndarray) -> np.ndarray:
        """The bank channel's reference with the heading loop's correction (module docstring)."""
        assert self._heading_channels is not None          # only with the heading loop on
        bank = self._heading_channels[1]
        (kp, ki), (e_psi, integral) = self.heading_to_bank, self._heading_error
        self.bank_from_heading_rad = -(kp * e_psi + ki * integral)
        r = r.copy()
        r[bank] += self.bank_from_heading_rad
        return r

    def _throttle(self, airspeed_ftps: float) -> float:
        kp, ki = self.autothrottle
        error = self.airspeed0_ftps - airspeed_ftps
        trim = self.trim_command.get("throttle_frac", 0.0)
        unclipped = trim + kp * error + ki * (self._speed_integral_ft + error * self.period_s)
        if 0.0 < unclipped < 1.0:                  # anti-windup: integrate only when not saturated
            self._speed_integral_ft += error * self.period_s
        return float(np.clip(unclipped, 0.0, 1.0))

    def parameter_norms(self) -> dict:
        return self.mrac.parameter_norms()


def _row_weights(weights: tuple, state_names, dim_omega: int) -> np.ndarray:
    """Γζ's diagonal over ω = [Δx, Δu(k−1)…, r, 1]: the named states' weights, 1 elsewhere."""
    w = np.ones(dim_omega)
    for name, weight in weights:
        if name not in state_names:
            raise design.DesignError(f"fcc.adaptation_weights: unknown state {name!r}; states: {list(state_names)}")
        if not 0.0 < weight <= 1.0:
            raise design.DesignError(f"fcc.adaptation_weights.{name}: must be in (0, 1], got {weight}")
        w[list(state_names).index(name)] = weight
    return w


def _heading_and_bank_channels(gains: tuple[float, float], C: np.ndarray, state_names) -> tuple[int, int]:
    """Indices of the one output that contains psi_rad and the one that contains phi_rad (rows of C):
    the heading loop's channels."""
    if min(gains) < 0:
        raise design.DesignError(f"heading_to_bank_kp and heading_to_bank_ki_per_s must be >= 0, got {gains}")
    channels = []
    for state in ("psi_rad", "phi_rad"):
        rows = np.flatnonzero(C[:, list(state_names).index(state)])
        if len(rows) != 1:
            raise design.DesignError(f"heading_to_bank needs {state} in exactly one output (fcc.outputs), "
                                     f"found it in {len(rows)}")
        channels.append(int(rows[0]))
    return channels[0], channels[1]


def _continuous_law(Ad, Bd, C, period_s: float, loop: LoopConfig, op: OperatingPoint,
                    input_names) -> ContinuousTimeLaw:
    """The chapter-3/4, 6, 8, 9 or 10 law on the continuous model behind the operating point's sampled
    (Ad, Bd); chapter 10's also on each scheduled operating point's."""
    A, B = ct_mrac.from_sampled(Ad, Bd, period_s)
    if loop.law == "inverse":
        return InverseCompensatingMRAC(A, B, C, period_s, loop.inverse)
    if loop.law == "sensor":
        return SensorCompensatingMRAC(A, B, C, period_s, tuple(op.state_names), loop.sensor)
    if loop.law == "piecewise":
        models = [(A, B)]
        for point in op.schedule:
            if point.A is None or point.B_by_input is None:
                raise design.DesignError("fcc.law = \"piecewise\": the operating-point file's schedule has no "
                                         "linearisation for its changes (write it again with this version)")
            Bi, _ = op.input_columns(input_names, point.B_by_input)
            models.append(ct_mrac.from_sampled(point.A, Bi, period_s))
        return PiecewiseMRAC(models, C, period_s, loop.continuous, loop.piecewise)
    config = loop.disturbance if loop.law == "disturbance" else loop.continuous
    return ContinuousMRAC(A, B, C, period_s, None, config)   # Kp's minor signs: the nominal model's
