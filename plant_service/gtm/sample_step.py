"""One sample of the GTM plant, compiled: servos and loop delays (ftc_aircraft.servos), actuator nonlinearities, engine
lag, Dryden turbulence and RK4 over the sample's integration steps (commands held: zero-order hold).

The plant's whole state is one flat vector (`Layout`): rigid body, servo positions, turbulence
filters, gust, engine lag, time, then the delay lines (uplink commands, surface outputs, sensor
downlink, oldest row first) and the backlash positions. `step` returns the next vector; the
readable NumPy statement of the same sample is `plant_service.gtm.reference.step`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ftc_aircraft.servos import SERVO_SURFACES, servo_step, shift_in
from plant_service.gtm import aero, kernel

RIGID, SERVO, TURBULENCE, GUST, LAG, TIME, FIXED = 0, 12, 28, 33, 36, 38, 39
SENSED_ROW = 12 + 16 + 3          # rigid state, servo positions, body-axis wind of one integration step
SERVO_TO_SURFACE = np.array([aero.SURFACES.index(name) for name in SERVO_SURFACES])
# wind vector: [steady NED (3) ft/s, periodic amplitude NED (3) ft/s, periodic ω rad/s,
#               σ_u σ_v σ_w ft/s, scale length ft]
N_WIND = 11
SJA_LOWEST_DEG = 20.0      # the SJA model's virtual deflection is kept above −this about trim



@dataclass(frozen=True)
class Layout:
    """Where each part of the state sits in the flat vector, for the plant's delay lengths."""

    command_delay_steps: int
    output_delay_steps: int
    sensor_delay_steps: int
    n_backlash: int

    @property
    def commands(self) -> int:
        return FIXED

    @property
    def outputs(self) -> int:
        return FIXED + 16 * self.command_delay_steps

    @property
    def sensed(self) -> int:
        return self.outputs + 16 * self.output_delay_steps

    @property
    def backlash(self) -> int:
        return self.sensed + SENSED_ROW * (self.sensor_delay_steps + 1)

    @property
    def size(self) -> int:
        return self.backlash + self.n_backlash

    @property
    def dims(self) -> np.ndarray:
        return np.array([self.command_delay_steps, self.output_delay_steps, self.sensor_delay_steps,
                         self.n_backlash], dtype=np.int64)


@njit(cache=True)
def _nonlinearities(seen, x, backlash_at, dead_zone, backlash, sja):
    """Chapter 8's actuator nonlinearities between servos and surfaces (rows: servo index, trim,
    two parameters): dead-zone and backlash of widths [b_l, b_r], SJA [θ1, θ2] (8.1.13)."""
    for k in range(dead_zone.shape[1]):
        i = int(dead_zone[0, k])
        v = seen[i] - dead_zone[1, k]
        b_l, b_r = dead_zone[2, k], dead_zone[3, k]
        seen[i] = dead_zone[1, k] + (v - b_r if v >= b_r else (v - b_l if v <= b_l else 0.0))
    for k in range(backlash.shape[1]):
        i = int(backlash[0, k])
        v = seen[i] - backlash[1, k]
        y = min(max(x[backlash_at + k], v - backlash[3, k]), v - backlash[2, k])
        x[backlash_at + k] = y
        seen[i] = backlash[1, k] + y
    for k in range(sja.shape[1]):
        i = int(sja[0, k])
        theta1, theta2 = sja[2, k], sja[3, k]
        v = max(seen[i] - sja[1, k], theta1 / (theta2 + SJA_LOWEST_DEG))
        seen[i] = sja[1, k] + theta2 - theta1 / v


@njit(cache=True)
def _turbulence(x, wind, noise_row, speed_ftps, h):
    """Dryden filters (turbulence.py) one step h with the noise held; exact discretisation of
    H_u = 1/(1 + τs) and of the double pole 1/(1 + τs)² of H_v, H_w, τ = L/V rounded to 1 ms."""
    v = max(speed_ftps, 1.0)
    length = wind[10]
    tau = round(length / v, 3)
    r = h / tau
    e = math.exp(-r)
    one_minus_e = -math.expm1(-r)
    scale = math.sqrt(math.pi / h)
    n_u, n_v, n_w = noise_row[0] * scale, noise_row[1] * scale, noise_row[2] * scale
    xu = e * x[TURBULENCE] + one_minus_e * n_u
    x[TURBULENCE] = xu
    # e^{Ah} = e^{−h/τ}[[1 + h/τ, h], [−h/τ², 1 − h/τ]], ∫0^h e^{As} ds [0, 1] = [τ²(1 − e(1 + h/τ)), h e]
    b0, b1 = tau * tau * (one_minus_e - r * e), h * e
    c0, c1 = 1 / tau ** 2, math.sqrt(3) / tau
    gain = math.sqrt(length / (math.pi * v))
    x[GUST] = wind[7] * math.sqrt(2 * length / (math.pi * v)) * xu
    for axis, at, n in ((1, TURBULENCE + 1, n_v), (2, TURBULENCE + 3, n_w)):
        s0, s1 = x[at], x[at + 1]
        x[at] = e * ((1 + r) * s0 + h * s1) + b0 * n
        x[at + 1] = e * (-(h / tau ** 2) * s0 + (1 - r) * s1) + b1 * n
        x[GUST + axis] = wind[7 + axis] * gain * (c0 * x[at] + c1 * x[at + 1])


@njit(cache=True)
def step(state, u, noise, dims, h, servo_map, actuator, fail_mode, fail_value, dead_zone, backlash, sja, lag,
         case, gain, has_wind, wind, meta, axes, data, flaps, airframe, geometry, rpm_poly, thrust_poly, legacy,
         mass):
    """The state one sample on: len(noise) integration steps of h [s] with the grouped inputs u =
    [elevator, aileron, rudder (deg), throttle (0..1)] held; servo_map takes u to the 16 servo
    commands. lag: rows A (2), B, C of the engine lag's exact step; noise: the turbulence's unit
    white noise per integration step (read only with has_wind)."""
    command = np.zeros(16)
    for i in range(16):
        for j in range(4):
            command[i] += servo_map[i, j] * u[j]
    throttle_cmd_pct = 100.0 * u[3]
    x = state.copy()
    n_sensor = dims[2]
    sensed_at = FIXED + 16 * (dims[0] + dims[1])
    backlash_at = sensed_at + SENSED_ROW * (n_sensor + 1)
    s = np.zeros(kernel.N_SURFACES)
    wind_body = np.zeros(3)
    row = np.empty(SENSED_ROW)
    n_cmd, n_out = dims[0], dims[1]
    for k in range(noise.shape[0]):
        seen = servo_step(x, SERVO, FIXED, n_cmd, FIXED + 16 * n_cmd, n_out, command, actuator, fail_mode, fail_value)
        _nonlinearities(seen, x, backlash_at, dead_zone, backlash, sja)
        for i in range(16):
            s[SERVO_TO_SURFACE[i]] = seen[i]
        l0, l1 = x[LAG], x[LAG + 1]
        x[LAG] = lag[0, 0] * l0 + lag[0, 1] * l1 + lag[2, 0] * throttle_cmd_pct
        x[LAG + 1] = lag[1, 0] * l0 + lag[1, 1] * l1 + lag[2, 1] * throttle_cmd_pct
        throttle = lag[3, 0] * x[LAG] + lag[3, 1] * x[LAG + 1]
        rigid = x[RIGID:RIGID + 12].copy()
        if has_wind:
            speed = math.sqrt(rigid[0] ** 2 + rigid[1] ** 2 + rigid[2] ** 2)
            _turbulence(x, wind, noise[k], speed, h)
            wave = math.sin(wind[6] * (x[TIME] + h / 2))
            ned = np.array([wind[0] + wind[3] * wave, wind[1] + wind[4] * wave, wind[2] + wind[5] * wave])
            wind_body = kernel.dcm_body_from_ned(rigid[9], rigid[10], rigid[11]) @ ned + x[GUST:GUST + 3]
        x[RIGID:RIGID + 12] = kernel.rk4(rigid, h, s, throttle, throttle, case, gain, wind_body,
                                         meta, axes, data, flaps, airframe, geometry, rpm_poly,
                                         thrust_poly, legacy, mass)
        x[TIME] += h
        row[0:12] = x[RIGID:RIGID + 12]
        row[12:28] = x[SERVO:SERVO + 16]
        row[28:31] = wind_body
        shift_in(x, sensed_at, n_sensor + 1, SENSED_ROW, row)
    return x
