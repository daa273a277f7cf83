"""GTM surface actuators and loop delays (AERO_MODEL.md §7), sampled at the integration step h.

Per surface: first-order servo ẏ = clamp(ω (cmd + bias − y), ±rate), y within its limits
(ω = 2π·5 rad/s, 300 °/s). Sampled here as y ← clamp(y + clamp((1 − e^{−ωh})(cmd − y), ±rate·h))
with the command held over each step (exact for the linear part, rate limit per step). Delays as
whole integration steps: uplink command 5 ms, surface output 10 ms, sensor downlink 15 ms, so h
must divide each (h = 5 ms). Biases are 0 (trim sets the surfaces directly, §10).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

# every servoed aerodynamic surface (the stabilizer has no actuator); spoilers and flaps sit at 0
# unless a failure moves them
SERVO_SURFACES = ("ELLOB", "ELLIB", "ELRIB", "ELROB", "AILL", "AILR", "RUDU", "RUDL",
                  "SPLLIB", "SPLLOB", "SPLRIB", "SPLROB", "FLAPLIB", "FLAPLOB", "FLAPRIB", "FLAPROB")


@dataclass(frozen=True)
class ActuatorSpec:
    alpha: np.ndarray           # 1 − e^{−ω h} per surface
    rate_step: np.ndarray       # rate limit × h [deg]
    lower: np.ndarray           # position limits [deg]
    upper: np.ndarray
    command_delay_steps: int
    output_delay_steps: int
    sensor_delay_steps: int


def spec(params: dict, step_s: float, delay_scale: float = 1.0) -> ActuatorSpec:
    """delay_scale multiplies the three loop delays (a robustness study: the FCC was designed for
    the nominal ones); each scaled delay must be a whole number of integration steps."""
    a = params["actuators"]
    d = params["delays_and_filters"]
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

    omega = np.array([2 * math.pi * a[s]["freq_Hz"] for s in SERVO_SURFACES])
    return ActuatorSpec(alpha=1 - np.exp(-omega * step_s),
                        rate_step=np.array([a[s]["rate_limit_degps"] * step_s for s in SERVO_SURFACES]),
                        lower=np.array([a[s]["pos_min_deg"] for s in SERVO_SURFACES]),
                        upper=np.array([a[s]["pos_max_deg"] for s in SERVO_SURFACES]),
                        command_delay_steps=steps(d["uplink_command_delay_s"], "uplink command"),
                        output_delay_steps=steps(d["actuator_output_delay_s"], "surface output"),
                        sensor_delay_steps=steps(d["downlink_sensor_delay_s"], "sensor downlink"))


@dataclass(frozen=True)
class ActuatorState:
    position: np.ndarray             # servo outputs y [deg], SERVO_SURFACES order
    commands: tuple                  # uplink delay line (oldest first)
    outputs: tuple                   # surface-output delay line (oldest first)


def ideal_spec() -> ActuatorSpec:
    """Ideal actuators (the dissertation's linearization bypasses them): the surface is the command."""
    n = len(SERVO_SURFACES)
    return ActuatorSpec(alpha=np.ones(n), rate_step=np.full(n, np.inf), lower=np.full(n, -np.inf),
                        upper=np.full(n, np.inf), command_delay_steps=0, output_delay_steps=0, sensor_delay_steps=0)


def initial(s: ActuatorSpec, command: np.ndarray) -> ActuatorState:
    """At rest at `command` (trim): every delay line full of it."""
    y = np.clip(np.asarray(command, dtype=float), s.lower, s.upper)
    return ActuatorState(y, (y,) * s.command_delay_steps, (y,) * s.output_delay_steps)


def step(s: ActuatorSpec, state: ActuatorState, command: np.ndarray,
         failures: dict | None = None) -> tuple[ActuatorState, np.ndarray]:
    """One integration step: returns the new state and the surfaces the airframe sees now.
    `failures` maps a surface name to its ActuatorFault ((2.1.16): lock, hard_over, float; a loss
    of effectiveness acts on the aerodynamics, not here)."""
    commands = deque(state.commands)
    commands.append(np.asarray(command, dtype=float))
    servo_input = (commands.popleft() if s.command_delay_steps else commands.pop()).copy()
    frozen = np.zeros(len(SERVO_SURFACES), dtype=bool)
    for name, fault in (failures or {}).items():
        i = SERVO_SURFACES.index(name)
        if fault.mode == "lock":
            frozen[i] = True
        elif fault.mode == "hard_over":
            # a runaway: driven past the stop at the rate limit, held there by the position limit
            limit = s.upper[i] if fault.value > 0 else s.lower[i]
            servo_input[i] = limit + 1e3 * fault.value if np.isfinite(limit) else 30.0 * fault.value
        elif fault.mode == "float":
            servo_input[i] = 0.0
    # y(k+1) = clamp(y + clamp((1 − e^{−ωh}) (cmd − y), ±rate·h), lower, upper); locked: y(k+1) = y(k)
    move = np.clip(s.alpha * (servo_input - state.position), -s.rate_step, s.rate_step)
    move[frozen] = 0.0
    y = np.clip(state.position + move, s.lower, s.upper)
    outputs = deque(state.outputs)
    outputs.append(y)
    seen = outputs.popleft() if s.output_delay_steps else outputs.pop()
    return ActuatorState(y, tuple(commands), tuple(outputs)), seen


def grouped_controls(elevator_deg=0.0, aileron_deg=0.0, rudder_deg=0.0, throttle_pct=0.0) -> dict:
    """The grouped pilot inputs as GTM surfaces (§1)."""
    c = {k: elevator_deg for k in ("ELLOB", "ELLIB", "ELRIB", "ELROB")}
    c.update(AILL=-aileron_deg, AILR=aileron_deg, RUDU=rudder_deg, RUDL=rudder_deg,
             throttle_left_pct=throttle_pct, throttle_right_pct=throttle_pct)
    return c
