"""The nonlinear GTM T2 as a plant model: the swappable component the plant core drives.

Integration: classical RK4 over steps that divide the sample period T, commands held over each
sample (zero-order hold). The engines follow the throttle through their lag (AERO_MODEL.md §6).
Two actuator models:
- ideal (the dissertation's linearization bypasses actuators, §10 of AERO_MODEL.md): the surface
  commanded is the surface flown (no lag, limits or delays);
- realistic (default): 5 Hz servos with rate and position limits and the 5/10/15 ms command,
  surface and sensor delays (plant_service.gtm.actuators), integration step 5 ms; the sensors
  report the state and surfaces of 15 ms ago.
Trim and linearization always use the ideal path (AERO_MODEL.md §10).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ftc_aircraft import air_data, servos
from ftc_bus.errors import ConfigError
from ftc_bus.messages import MONITORED_SERVOS
from plant_service.gtm import actuators, aero, kernel, sample_step
from plant_service.gtm import trim as gtm_trim
from plant_service.gtm.model import GTM
from plant_service.gtm.sample_step import SJA_LOWEST_DEG
from plant_service.sampling import zoh

# Plant inputs (all of HIL_ACTUATOR_CONTROLS' surfaces) and the ones the chapter-7 FCC adapts.
INPUT_NAMES = ("elevator_deg", "aileron_deg", "rudder_deg", "throttle_frac")
CONTROLLED_INPUTS = ("elevator_deg", "rudder_deg")
# dissertation order [u w q θ v r p φ ψ] as indices into GTM's [u v w p q r lat lon h φ θ ψ]
DISSERTATION_ORDER = [0, 2, 4, 10, 1, 5, 3, 9, 11]
STATE_NAMES = ("u_b_ftps", "w_b_ftps", "q_radps", "theta_rad", "v_b_ftps", "r_radps", "p_radps",
               "phi_rad", "psi_rad")


class GtmState(NamedTuple):
    """Plant state as one flat vector (sample_step.Layout): rigid body, servos, turbulence filters,
    gust, engine lag, time, the delay lines and the backlash positions. Immutable by convention:
    NonlinearGTM.step returns a new one."""

    vector: np.ndarray
    layout: sample_step.Layout

    @property
    def rigid(self) -> np.ndarray:
        """x = [u v w (ft/s), p q r (rad/s), lat lon (rad), h (ft), φ θ ψ (rad)] now (GTM order)."""
        return self.vector[sample_step.RIGID:sample_step.RIGID + 12]

    @property
    def servo_position(self) -> np.ndarray:
        """Servo outputs [deg], actuators.SERVO_SURFACES order."""
        return self.vector[sample_step.SERVO:sample_step.SERVO + 16]

    @property
    def gust_ftps(self) -> np.ndarray:
        """Body-axis Dryden gust velocity now [ft/s]."""
        return self.vector[sample_step.GUST:sample_step.GUST + 3]

    @property
    def engine_lag(self) -> np.ndarray:
        return self.vector[sample_step.LAG:sample_step.LAG + 2]

    @property
    def time_s(self) -> float:
        return float(self.vector[sample_step.TIME])

    @property
    def sensed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the sensors read (the oldest row of the downlink delay line): rigid state, servo
        positions, body-axis wind [ft/s]."""
        at = self.layout.sensed
        row = self.vector[at:at + sample_step.SENSED_ROW]
        return row[:12], row[12:28], row[28:31]

    def with_rigid(self, rigid: np.ndarray) -> "GtmState":
        """The same state with another rigid-body state now (the delay lines kept)."""
        vector = self.vector.copy()
        vector[sample_step.RIGID:sample_step.RIGID + 12] = rigid
        return GtmState(vector, self.layout)


class NonlinearGTM:
    def __init__(self, period_s: float, parameter_set: str = "v1308", eas_kts: float = 90.0,
                 altitude_ft: float = 800.0, gamma_deg: float = 0.0, integration_step_s: float | None = None,
                 ideal_actuators: bool = False, seed: int = 0, delay_scale: float = 1.0,
                 dead_zone_deg: dict | None = None, backlash_deg: dict | None = None, sja: dict | None = None):
        """dead_zone_deg: an actuator nonlinearity between chosen servos and their surfaces (the
        plant side of chapter 8): servo name → half-width b, or [b_l, b_r] (b_l ≤ 0 ≤ b_r), of a
        dead-zone about the servo's trim position, surface = trim + N(servo − trim) with
        N(v) = v − b_r for v ≥ b_r, 0 for b_l < v < b_r, v − b_l for v ≤ b_l (slopes 1; the text only
        cites dead-zone parametrisations, (2.1.18)). The servo's own position sensor reads the servo.
        backlash_deg: a backlash (a gap in the linkage) between chosen servos and their surfaces, in
        the same form: the surface stays where it is until the servo has taken up the gap, then is
        dragged along with slope 1; y ← min(max(y, v − b_r), v − b_l) about trim, checked every
        integration step. Both start centred at trim.
        sja: chapter 8's synthetic-jet actuator in place of chosen surfaces, servo name → [θ1, θ2]
        (θ1 > 0): the command v about trim (the squared peak-to-peak voltage, V²) gives the virtual
        deflection trim + θ2 − θ1/v [deg] (8.1.13). The text states no range; v is held at or above
        θ1/(θ2 + SJA_LOWEST_DEG) so that the deflection stays above −SJA_LOWEST_DEG (v ≤ 0, no jet
        command, gives that lowest value)."""
        self.ideal_actuators = bool(ideal_actuators)
        self._rng = np.random.default_rng(seed)      # turbulence: the same run twice gives the same gusts
        if integration_step_s is None:
            integration_step_s = 0.01 if self.ideal_actuators else 0.005
        substeps = period_s / integration_step_s
        if not period_s > 0 or abs(substeps - round(substeps)) > 1e-9 or round(substeps) < 1:
            raise ConfigError(f"integration step {integration_step_s} s must divide the sample period {period_s} s")
        self.period_s = float(period_s)
        self.substeps = int(round(substeps))
        self.gtm = GTM(parameter_set)
        self.name = f"gtm-t2-{parameter_set}"
        self.input_names = INPUT_NAMES
        self.damage_cases = {c["case"]: c["name"] for c in self.gtm.params["damage_cases"]}
        self.eas_kts, self.altitude_ft, self.gamma_deg = eas_kts, altitude_ft, gamma_deg
        self.trim = gtm_trim.trim(self.gtm, eas_kts, altitude_ft, gamma_deg)
        self.u_trim = np.array([self.trim.elevator_deg, self.trim.aileron_deg, self.trim.rudder_deg,
                                self.trim.throttle_pct / 100.0])
        self._op: dict | None = None
        self.servo_description = actuators.description(self.gtm.params, self.ideal_actuators)
        self.actuators = servos.spec(self.servo_description, integration_step_s, delay_scale)
        self.delay_scale = float(delay_scale)
        self.actuator_names = actuators.SERVO_SURFACES
        # servo commands from the grouped inputs: a linear map (gtm_trim.grouped_controls)
        self._servo_map = np.array([[self.controls(np.eye(4)[c]).get(name, 0.0) for c in range(4)]
                                    for name in actuators.SERVO_SURFACES])
        trim_deg = self.servo_commands(self.u_trim)
        self.dead_zone = _gap(dead_zone_deg or {}, trim_deg, "dead_zone_deg")
        self.backlash = _gap(backlash_deg or {}, trim_deg, "backlash_deg")
        self.sja = _sja(sja or {}, trim_deg)
        named = [*(dead_zone_deg or {}), *(backlash_deg or {}), *(sja or {})]
        twice = sorted({name for name in named if named.count(name) > 1})
        if twice:
            raise ConfigError(f"servos {twice} have more than one of dead_zone_deg, backlash_deg, sja: "
                             "one nonlinearity per servo")
        self.supports_wind = True
        # engine throttle lag (−0.1474 s + 0.7314)/(s² + 1.336 s + 0.7314) (AERO_MODEL.md §6), exact ZOH per step
        lag = self.gtm.params["engines"]["throttle_lag_state_space"]
        self.lag_a, self.lag_b = zoh(lag["A"], lag["B"], self.period_s / self.substeps)
        self.lag_c = np.array(lag["C"], dtype=float)
        self.layout = sample_step.Layout(self.actuators.command_delay_steps, self.actuators.output_delay_steps,
                                         self.actuators.sensor_delay_steps,
                                         0 if self.backlash is None else len(self.backlash[0]))
        # the compiled sample's fixed arguments (sample_step.step)
        none = np.zeros((4, 0))
        self._actuator_rows = self.actuators.rows
        self._nonlinearity_rows = tuple(none if table is None else np.array(table, dtype=float)
                                        for table in (self.dead_zone, self.backlash, self.sja))
        self._lag_rows = np.array([*self.lag_a, self.lag_b, self.lag_c])
        self._no_noise = np.zeros((self.substeps, 3))
        self._faults_seen, self._has_wind = None, False
        self._bound: tuple = ()           # the compiled sample's arguments after (state, u, noise): _bind

    def initial_state(self) -> "GtmState":
        """At trim: servos at rest on the trim commands, every delay line full of now, the engine
        lag in steady state (unit DC gain), no gust."""
        lay = self.layout
        y = actuators.initial(self.actuators, self.servo_commands(self.u_trim)).position
        x = np.zeros(lay.size)
        x[sample_step.RIGID:sample_step.RIGID + 12] = self.trim.x
        x[sample_step.SERVO:sample_step.SERVO + 16] = y
        x[sample_step.LAG:sample_step.LAG + 2] = [0.0, 100.0 * self.u_trim[3] / 0.7314]
        x[lay.commands:lay.sensed] = np.tile(y, lay.command_delay_steps + lay.output_delay_steps)
        x[lay.sensed:lay.backlash] = np.tile(np.concatenate([self.trim.x, y, np.zeros(3)]), lay.sensor_delay_steps + 1)
        return GtmState(x, lay)

    def servo_commands(self, u: np.ndarray) -> np.ndarray:
        """The 16 servo commands [deg] (actuators.SERVO_SURFACES) of the grouped inputs u."""
        return self._servo_map @ np.asarray(u, dtype=float)

    @staticmethod
    def controls(u: np.ndarray) -> dict:
        elevator, aileron, rudder, throttle = u
        return gtm_trim.grouped_controls(elevator, aileron, rudder, 100.0 * throttle)

    def _bind(self, faults) -> None:
        """The kernel's arguments after (state, u, noise) under these active faults: failure mode
        and value per servo, effectiveness per surface, damage case, wind. Rebuilt only when the
        active faults change (they are immutable)."""
        mode = np.zeros(16, dtype=np.int64)
        value = np.zeros(16)
        for name, fault in faults.actuators.items():
            if fault.mode != "loss":
                i = actuators.SERVO_SURFACES.index(name)
                mode[i], value[i] = servos.FAILURE_CODES[fault.mode], fault.value
        losses = {k: f.value for k, f in faults.actuators.items() if f.mode == "loss"}
        wind = faults.wind
        wind_row = np.zeros(sample_step.N_WIND) if wind is None else np.array(
            [wind.north_ftps, wind.east_ftps, wind.down_ftps, *wind.periodic_ftps, wind.periodic_freq_radps,
             wind.sigma_u_ftps, wind.sigma_v_ftps, wind.sigma_w_ftps, wind.scale_length_ft])
        case = int(faults.damage_case)
        self._has_wind = wind is not None
        self._bound = (self.layout.dims, self.period_s / self.substeps, self._servo_map, self._actuator_rows,
                       mode, value, *self._nonlinearity_rows, self._lag_rows, case,
                       self.gtm.surface_gains(case, losses), self._has_wind, wind_row,
                       *self.gtm.airframe_args(case))
        self._faults_seen = faults

    def step(self, x: "GtmState", u: np.ndarray, faults) -> "GtmState":
        """State at (k+1)T from the state at kT with u held over the sample, under the active faults
        (sample_step.step, compiled)."""
        if faults is not self._faults_seen:
            self._bind(faults)
        noise = self._rng.standard_normal((self.substeps, 3)) if self._has_wind else self._no_noise
        return GtmState(sample_step.step(x.vector, np.ascontiguousarray(u, dtype=float), noise, *self._bound),
                        self.layout)

    def validity(self, x: "GtmState") -> str | None:
        """Why the simulation is no longer trustworthy, or None: a non-finite state, or α/β outside
        the aerodynamic database (−5..85°, ±45°), where the tables extrapolate (AERO_MODEL.md §11)."""
        if not np.all(np.isfinite(x.rigid)):
            return "diverged: non-finite state"
        _tas, alpha, beta, *_ = self.gtm.air_data(x.rigid)
        if not (-5.0 <= alpha <= 85.0 and -45.0 <= beta <= 45.0):
            return f"aero tables extrapolated: alpha {alpha:.0f} deg, beta {beta:.0f} deg"
        return None

    def sensors(self, x: "GtmState") -> dict:
        rigid, position, wind_body = x.sensed      # 15 ms ago (realistic), or now (ideal)
        surf = dict(zip(actuators.SERVO_SURFACES, position.tolist()))
        # surface potentiometers, grouped as commanded (the elevator: the mean of its four segments)
        return {**self._rigid_sensors(rigid, wind_body),
                "elevator_deg": (surf["ELLOB"] + surf["ELLIB"] + surf["ELRIB"] + surf["ELROB"]) / 4,
                "aileron_deg": (surf["AILR"] - surf["AILL"]) / 2,
                "rudder_deg": (surf["RUDU"] + surf["RUDL"]) / 2,
                "servo_deg": tuple(surf[name] for name in MONITORED_SERVOS)}   # each servo's own sensor

    def _rigid_sensors(self, x: np.ndarray, wind_body=(0.0, 0.0, 0.0)) -> dict:
        tas, alpha, beta = air_data.vane_angles(*(float(x[i] - wind_body[i]) for i in range(3)))   # air data
        lat0, lon0 = self.trim.x[6], self.trim.x[7]
        radius = self.gtm.earth_radius_ft + x[8]
        return {**dict(zip(STATE_NAMES, x[DISSERTATION_ORDER].tolist())),
                "north_ft": (x[6] - lat0) * radius, "east_ft": (x[7] - lon0) * radius * math.cos(lat0),
                "down_ft": -(x[8] - self.altitude_ft), "airspeed_ftps": tas, "altitude_ft": float(x[8]),
                "alpha_rad": alpha, "beta_rad": beta}

    def discrete_jacobians(self, x0: np.ndarray, u0: np.ndarray, damage_case: int = 0, rel_step: float = 1e-5,
                           with_wind: bool = False):
        """"Discretise, then linearise" (§7.1–7.2): central differences of the one-step map x(k) → x(k+1)
        at (x0, u0); A = ∂fd/∂x (7.2.7), B = ∂fd/∂u (7.2.8), f0 = fd(x0, u0) − x0 (7.2.9). Full rigid
        state, ideal actuators (the linearization bypasses them, AERO_MODEL.md §10). with_wind: B has
        three more columns, ∂fd/∂w of a body wind w held over the sample (air_data.WIND_INPUTS)."""

        h = self.period_s / self.substeps
        gains, no_wind = self.gtm.surface_gains(damage_case), np.zeros(3)
        airframe = self.gtm.airframe_args(damage_case)

        def one_step(x, u):
            controls = self.controls(u[:4])
            surfaces = np.array([float(controls.get(k, 0.0)) for k in aero.SURFACES])
            throttle = controls["throttle_left_pct"]
            wind = u[4:] if len(u) > 4 else no_wind
            for _ in range(self.substeps):
                x = kernel.rk4(x, h, surfaces, throttle, throttle, damage_case, gains, wind, *airframe)
            return x

        if with_wind:
            u0 = np.concatenate([u0, no_wind])

        n, m = len(x0), len(u0)
        A, B = np.zeros((n, n)), np.zeros((n, m))
        for j in range(n):
            d = np.zeros(n)
            d[j] = rel_step * max(1.0, abs(x0[j]))
            A[:, j] = (one_step(x0 + d, u0) - one_step(x0 - d, u0)) / (2 * d[j])
        for j in range(m):
            d = np.zeros(m)
            d[j] = rel_step * max(1.0, abs(u0[j]))
            B[:, j] = (one_step(x0, u0 + d) - one_step(x0, u0 - d)) / (2 * d[j])
        return A, B, one_step(x0, u0) - x0

    def linearize(self, damage_case: int = 0, discrete: bool = False, inputs=CONTROLLED_INPUTS,
                  settle_s: float = 0.0) -> dict:
        """(A, B, f0) at the trim point, dissertation state order, the given inputs (default: the
        chapter-7 FCC's). Continuous: f0 = f(x0, u0) (2.2.1); discrete: discretise, then linearise
        (7.2.7)–(7.2.9). settle_s > 0 (continuous only): GTM_DesignSim's linmodel procedure, by which
        the dissertation's (A2, B2, f0) of (4.4.1) were made: the Jacobians at the state x_s after
        settle_s of flight from the trim with the damage on and the trim surfaces held
        (gtm.trim.settle), and f0 = x0 − x_s, the settling offset (not a derivative: docs/theory.md)."""
        unknown = set(inputs) - set(INPUT_NAMES)
        if unknown:
            raise ConfigError(f"unknown inputs {sorted(unknown)}; the GTM's are {INPUT_NAMES}")
        if settle_s < 0 or settle_s and discrete:
            raise ConfigError(f"settle_s = {settle_s}: the linmodel settling run is >= 0 s and continuous only")
        cols = [INPUT_NAMES.index(name) for name in inputs]
        i = DISSERTATION_ORDER
        if discrete:
            A, B, f0 = self.discrete_jacobians(self.trim.x, self.u_trim, damage_case)
            B = B[:, cols]
        else:
            groups = {name: {k: v for k, v in self.controls(np.eye(4)[c]).items() if v}
                      for name, c in zip(inputs, cols)}
            controls = self.controls(self.u_trim)
            x = (gtm_trim.settle(self.gtm, self.trim.x, controls, damage_case, settle_s) if settle_s
                 else self.trim.x)
            A, B, f0 = gtm_trim.jacobians(self.gtm, x, controls, groups, damage_case)
            if settle_s:
                f0 = self.trim.x - x
        return {"state_names": list(STATE_NAMES), "input_names": list(inputs),
                "discrete": discrete, "period_s": self.period_s if discrete else None, "damage_case": damage_case,
                "settle_s": settle_s, "f0_is": "x0 - x(settle_s)" if settle_s else "f(x0, u0)",
                "A": A[np.ix_(i, i)].tolist(), "B": B[i].tolist(), "f0": f0[i].tolist()}

    def operating_point(self) -> dict:
        if self._op is None:
            A, B, f0 = self.discrete_jacobians(self.trim.x, self.u_trim, with_wind=True)
            cols = [INPUT_NAMES.index(name) for name in CONTROLLED_INPUTS]
            i = DISSERTATION_ORDER
            C = np.zeros((2, 9))
            C[0, 3] = C[1, 8] = 1.0       # y = [θ, ψ] (§7.4.2)
            self._op = {
                "model": self.name, "period_s": self.period_s, "airspeed_kts_eas": self.eas_kts,
                "altitude_ft": self.altitude_ft, "gamma_deg": self.gamma_deg,
                "state_names": list(STATE_NAMES), "x0": self.trim.x[i].tolist(),
                "input_names": list(CONTROLLED_INPUTS), "u0": self.u_trim[cols].tolist(),
                "trim_command": dict(zip(INPUT_NAMES, self.u_trim.tolist())),
                "output_names": ["theta_rad", "psi_rad"], "C": C.tolist(),
                "A": A[np.ix_(i, i)].tolist(), "B": B[np.ix_(i, cols)].tolist(), "f0": f0[i].tolist(),
                # every plant input's column, for an FCC configured with other inputs (aileron, throttle),
                # and the body wind's (measured by the air data: the damage front's disturbance input)
                "B_by_input": {name: B[i, c].tolist() for c, name in enumerate(INPUT_NAMES + air_data.WIND_INPUTS)},
                "source": f"trim of {self.name} at {self.eas_kts} kt EAS, {self.altitude_ft} ft, γ = "
                          f"{self.gamma_deg}°, discretise-then-linearise at period_s (§7.1–7.2)",
                "damage_models": [self._damage_model(case) for case in sorted(self.damage_cases)],
            }
        return self._op

    def _damage_model(self, case: int) -> dict:
        """A damage case's sampled model at the healthy trim (operating_point.DamageModel)."""
        A, B, f = self.discrete_jacobians(self.trim.x, self.u_trim, case, with_wind=True)
        i = DISSERTATION_ORDER
        return {"case": case, "name": self.damage_cases[case], "A": A[np.ix_(i, i)].tolist(),
                "B_by_input": {name: B[i, c].tolist() for c, name in enumerate(INPUT_NAMES + air_data.WIND_INPUTS)},
                "f": f[i].tolist()}


def _servo_table(spec: dict, trim_deg: np.ndarray, option: str, parameters):
    """(index, trim, p1, p2) arrays of one nonlinearity's servos, None without any; parameters(name,
    value) → (p1, p2) checks one entry."""
    if not spec:
        return None
    rows = []
    for name, value in spec.items():
        if name not in actuators.SERVO_SURFACES:
            raise ConfigError(f"{option}: unknown servo {name!r}; known: {list(actuators.SERVO_SURFACES)}")
        i = actuators.SERVO_SURFACES.index(name)
        rows.append((i, trim_deg[i], *parameters(name, value)))
    return tuple(np.array(col) for col in zip(*rows))


def _gap(spec: dict, trim_deg: np.ndarray, option: str):
    """(index, trim, b_l, b_r) of the configured dead-zones or backlashes."""
    def widths(name, width):
        b_l, b_r = (-float(width), float(width)) if np.isscalar(width) else map(float, width)
        if not (np.isfinite(b_l) and np.isfinite(b_r) and b_l <= 0.0 <= b_r):
            raise ConfigError(f"{option}[{name!r}]: need b_l <= 0 <= b_r, finite; got {width!r}")
        return b_l, b_r
    return _servo_table(spec, trim_deg, option, widths)


def _sja(spec: dict, trim_deg: np.ndarray):
    """(index, trim, θ1, θ2) of the configured SJAs."""
    def thetas(name, pair):
        theta1, theta2 = map(float, pair)
        if not (np.isfinite(theta1) and np.isfinite(theta2) and theta1 > 0 and theta2 > -SJA_LOWEST_DEG):
            raise ConfigError(f"sja[{name!r}]: need finite [θ1, θ2] with θ1 > 0 and θ2 > {-SJA_LOWEST_DEG}; "
                             f"got {pair!r}")
        return theta1, theta2
    return _servo_table(spec, trim_deg, "sja", thetas)
