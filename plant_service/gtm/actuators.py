"""GTM surface actuators and loop delays (AERO_MODEL.md §7): their nominal description, and the
readable NumPy step the compiled one (ftc_aircraft.servos.servo_step) must match.

Per surface: first-order servo ẏ = clamp(ω (cmd + bias − y), ±rate), y within its limits
(ω = 2π·5 rad/s, 300 °/s). Sampled here as y ← clamp(y + clamp((1 − e^{−ωh})(cmd − y), ±rate·h))
with the command held over each step (exact for the linear part, rate limit per step). Delays as
whole integration steps: uplink command 5 ms, surface output 10 ms, sensor downlink 15 ms, so h
must divide each (h = 5 ms). Biases are 0 (trim sets the surfaces directly, §10).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from ftc_aircraft.operating_point import ServoDescription
from ftc_aircraft.servos import SERVO_SURFACES, ActuatorSpec


def description(params: dict, ideal: bool = False) -> ServoDescription:
    """The GTM's nominal servos and loop delays from its parameters (gtm_t2_params.json), for the
    operating-point file and the plant's ftc_aircraft.servos.spec."""
    a = params["actuators"]
    d = params["delays_and_filters"]
    return ServoDescription(ideal, SERVO_SURFACES, tuple(a[s]["freq_Hz"] for s in SERVO_SURFACES),
                            tuple(a[s]["rate_limit_degps"] for s in SERVO_SURFACES),
                            tuple(a[s]["pos_min_deg"] for s in SERVO_SURFACES),
                            tuple(a[s]["pos_max_deg"] for s in SERVO_SURFACES),
                            d["uplink_command_delay_s"], d["actuator_output_delay_s"], d["downlink_sensor_delay_s"])


@dataclass(frozen=True)
class ActuatorState:
    position: np.ndarray             # servo outputs y [deg], SERVO_SURFACES order
    commands: tuple                  # uplink delay line (oldest first)
    outputs: tuple                   # surface-output delay line (oldest first)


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
