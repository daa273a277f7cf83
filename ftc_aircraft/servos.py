"""The GTM's surface servos and loop delays (AERO_MODEL.md §7), sampled at the integration step h,
and their compiled step: the plant flies it (plant_service.gtm.sample_step) and the detector's
actuator monitor runs copies of it as its failure models (detector_service.actuator_monitor).

Per surface: first-order servo ẏ = clamp(ω (cmd − y), ±rate), y within its limits (ω = 2π·5 rad/s,
300 °/s). Sampled as y ← clamp(y + clamp((1 − e^{−ωh})(cmd − y), ±rate·h)) with the command held
over each step (exact for the linear part, rate limit per step). Delays as whole integration
steps: uplink command 5 ms, surface output 10 ms, sensor downlink 15 ms, so h must divide each
(h = 5 ms). Failure modes (2.1.16): lock in place, hard-over (a runaway past the stop, held by the
position limit), float (servo input lost: faired to 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ftc_aircraft.operating_point import ServoDescription

# every servoed aerodynamic surface (the stabilizer has no actuator); spoilers and flaps sit at 0
# unless a failure moves them
SERVO_SURFACES = ("ELLOB", "ELLIB", "ELRIB", "ELROB", "AILL", "AILR", "RUDU", "RUDL",
                  "SPLLIB", "SPLLOB", "SPLRIB", "SPLROB", "FLAPLIB", "FLAPLOB", "FLAPRIB", "FLAPROB")
N_SERVOS = len(SERVO_SURFACES)
# the compiled step's code per failure mode ((2.1.16); a loss of effectiveness acts on the
# aerodynamics, not on the servo)
FAIL_NONE, FAIL_LOCK, FAIL_HARD_OVER, FAIL_FLOAT = range(4)
FAILURE_CODES = {"lock": FAIL_LOCK, "hard_over": FAIL_HARD_OVER, "float": FAIL_FLOAT}


@dataclass(frozen=True)
class ActuatorSpec:
    alpha: np.ndarray           # 1 − e^{−ω h} per surface
    rate_step: np.ndarray       # rate limit × h [deg]
    lower: np.ndarray           # position limits [deg]
    upper: np.ndarray
    command_delay_steps: int
    output_delay_steps: int
    sensor_delay_steps: int

    @property
    def rows(self) -> np.ndarray:
        """[alpha, rate_step, lower, upper] as the compiled step takes them."""
        return np.array([self.alpha, self.rate_step, self.lower, self.upper])


def spec(servos: ServoDescription, step_s: float, delay_scale: float = 1.0) -> ActuatorSpec:
    """The servos sampled at the integration step step_s [s]. delay_scale multiplies the three
    loop delays (a robustness study: the FCC was designed for the nominal ones); each scaled delay
    must be a whole number of integration steps. Ideal servos give ideal_spec()."""
    if servos.ideal:
        return ideal_spec()
    if tuple(servos.surfaces) != SERVO_SURFACES:
        raise ValueError(f"servo description: expected the surfaces {SERVO_SURFACES}, got {servos.surfaces}")
    if not delay_scale >= 0:
        raise ValueError(f"delay_scale must be >= 0, got {delay_scale}")

    def steps(delay_s: float, what: str) -> int:
        delay_s = delay_s * delay_scale
        n = delay_s / step_s
        if abs(n - round(n)) > 1e-9:
            raise ValueError(f"integration step {step_s} s must divide the {what} delay {delay_s:.6g} s "
                             "for realistic actuators (0.005 s for the nominal delays; 0.00125 s with "
                             "delay_scale 0.75 or 1.25)")
        return int(round(n))

    omega = np.array([2 * math.pi * f for f in servos.freq_hz])
    return ActuatorSpec(alpha=1 - np.exp(-omega * step_s),
                        rate_step=np.array([r * step_s for r in servos.rate_limit_degps]),
                        lower=np.array(servos.pos_min_deg, dtype=float),
                        upper=np.array(servos.pos_max_deg, dtype=float),
                        command_delay_steps=steps(servos.uplink_command_delay_s, "uplink command"),
                        output_delay_steps=steps(servos.actuator_output_delay_s, "surface output"),
                        sensor_delay_steps=steps(servos.downlink_sensor_delay_s, "sensor downlink"))


def ideal_spec() -> ActuatorSpec:
    """Ideal actuators (the dissertation's linearization bypasses them): the surface is the command."""
    n = N_SERVOS
    return ActuatorSpec(alpha=np.ones(n), rate_step=np.full(n, np.inf), lower=np.full(n, -np.inf),
                        upper=np.full(n, np.inf), command_delay_steps=0, output_delay_steps=0, sensor_delay_steps=0)


def grouped_controls(elevator_deg=0.0, aileron_deg=0.0, rudder_deg=0.0, throttle_pct=0.0) -> dict:
    """The grouped pilot inputs as GTM surfaces (AERO_MODEL.md §1)."""
    c = {k: elevator_deg for k in ("ELLOB", "ELLIB", "ELRIB", "ELROB")}
    c.update(AILL=-aileron_deg, AILR=aileron_deg, RUDU=rudder_deg, RUDL=rudder_deg,
             throttle_left_pct=throttle_pct, throttle_right_pct=throttle_pct)
    return c


@njit(cache=True)
def shift_in(line, offset, rows, width, new):
    """Drop a delay line's oldest row (first), append `new` as its newest (last)."""
    for i in range(rows - 1):
        for j in range(width):
            line[offset + i * width + j] = line[offset + (i + 1) * width + j]
    for j in range(width):
        line[offset + (rows - 1) * width + j] = new[j]


@njit(cache=True)
def servo_step(x, servo_at, cmd_at, n_cmd, out_at, n_out, command, actuator, fail_mode, fail_value):
    """One integration step of the 16 servos whose positions sit at x[servo_at:servo_at + 16] and
    whose uplink and surface-output delay lines (n_cmd, n_out rows of 16, oldest first) at cmd_at,
    out_at: the uplink delay, the failure modes (2.1.16), y ← clamp(y + clamp((1 − e^{−ωh})(cmd − y),
    ±rate·h), limits), the output delay. actuator: ActuatorSpec.rows. Updates x in place; returns
    the surfaces the airframe sees now."""
    servo_input = np.empty(16)
    for i in range(16):
        servo_input[i] = x[cmd_at + i] if n_cmd else command[i]
    if n_cmd:
        shift_in(x, cmd_at, n_cmd, 16, command)
    alpha, rate_step, lower, upper = actuator[0], actuator[1], actuator[2], actuator[3]
    for i in range(16):
        mode = fail_mode[i]
        if mode == FAIL_HARD_OVER:   # a runaway past the stop, held by the position limit
            limit = upper[i] if fail_value[i] > 0 else lower[i]
            servo_input[i] = limit + 1e3 * fail_value[i] if math.isfinite(limit) else 30.0 * fail_value[i]
        elif mode == FAIL_FLOAT:
            servo_input[i] = 0.0
        y = x[servo_at + i]
        move = min(max(alpha[i] * (servo_input[i] - y), -rate_step[i]), rate_step[i])
        if mode == FAIL_LOCK:
            move = 0.0
        x[servo_at + i] = min(max(y + move, lower[i]), upper[i])
    seen = np.empty(16)
    for i in range(16):
        seen[i] = x[out_at + i] if n_out else x[servo_at + i]
    if n_out:
        shift_in(x, out_at, n_out, 16, x[servo_at:servo_at + 16])
    return seen


@dataclass(frozen=True)
class BankLayout:
    """One servo-model copy as a flat vector: positions, then the uplink, surface-output and sensor
    delay lines (16 per row, oldest row first; the sensor line holds sensor_delay_steps + 1 rows,
    its oldest what the position sensors report)."""

    command_delay_steps: int
    output_delay_steps: int
    sensor_delay_steps: int

    @property
    def commands(self) -> int:
        return N_SERVOS

    @property
    def outputs(self) -> int:
        return self.commands + N_SERVOS * self.command_delay_steps

    @property
    def sensed(self) -> int:
        return self.outputs + N_SERVOS * self.output_delay_steps

    @property
    def size(self) -> int:
        return self.sensed + N_SERVOS * (self.sensor_delay_steps + 1)

    @property
    def dims(self) -> np.ndarray:
        return np.array([self.command_delay_steps, self.output_delay_steps, self.sensor_delay_steps], dtype=np.int64)


@njit(cache=True)
def servo_models(states, dims, command, actuator, fail_mode, fail_value, substeps):
    """`substeps` integration steps of the servos alone, no airframe, for several copies at once
    (the actuator monitor's model bank): row m of `states` is copy m in BankLayout, fail_mode[m],
    fail_value[m] its failure per servo. Updates `states` in place; returns each copy's sensed
    positions (16 per row), the oldest row of its sensor delay line: what the plant's servo
    position sensors report."""
    n_cmd, n_out, n_sensor = dims[0], dims[1], dims[2]
    cmd_at = 16
    out_at = cmd_at + 16 * n_cmd
    sensed_at = out_at + 16 * n_out
    sensed = np.empty((states.shape[0], 16))
    for m in range(states.shape[0]):
        x = states[m]
        for _ in range(substeps):
            servo_step(x, 0, cmd_at, n_cmd, out_at, n_out, command, actuator, fail_mode[m], fail_value[m])
            shift_in(x, sensed_at, n_sensor + 1, 16, x[0:16])
        sensed[m] = x[sensed_at:sensed_at + 16]
    return sensed
