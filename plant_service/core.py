"""The plant core: sampled aircraft with held inputs, faults applied at sample boundaries.

Pure: no bus, no clock. The node drives it: `sample()` is what the sensors report at t = kT,
`advance(u)` integrates [kT, (k+1)T) with u held (zero-order hold).
"""

from __future__ import annotations

import math

import numpy as np

from ftc_bus.messages import PlantState, body_to_ned
from plant_service.faults import FaultManager


class PlantCore:
    def __init__(self, model, faults: FaultManager):
        self.model = model
        self.faults = faults
        self.period_usec = int(round(model.period_s * 1e6))
        self.k = 0
        self.x = model.initial_state()
        self.position_ned_ft = np.zeros(3)
        op = model.operating_point()
        self.u_trim = np.array(op["u0"], dtype=float)
        self.u_held = self.u_trim.copy()
        self._altitude0_ft = float(op.get("altitude_ft", 0.0))

    @property
    def time_usec(self) -> int:
        return self.k * self.period_usec

    def sample(self) -> PlantState:
        """Sensor readings at t = kT (faults due at kT applied first); the surface positions are
        those held over [(k−1)T, kT)."""
        self.faults.at_sample(self.time_usec)
        airspeed = math.sqrt(self.x[0] ** 2 + self.x[1] ** 2 + self.x[4] ** 2)
        north, east, down = self.position_ned_ft
        held = dict(zip(self.model.input_names, map(float, self.u_held)))   # surface position sensors
        return PlantState.from_vector(self.time_usec, self.x, north_ft=north, east_ft=east, down_ft=down,
                                      airspeed_ftps=airspeed, altitude_ft=self._altitude0_ft - down, **held)

    def advance(self, u: np.ndarray | None = None) -> None:
        """Integrate one sample; u (model input order) is held, None holds the previous one."""
        if u is not None:
            self.u_held = np.asarray(u, dtype=float)
        x_next = self.model.step(self.x, self.u_held, self.faults.active_damage)
        # Display-only position: NED velocity at the two sample ends, trapezoidal.
        v0 = _ned_velocity(self.x)
        v1 = _ned_velocity(x_next)
        self.position_ned_ft += 0.5 * (v0 + v1) * self.model.period_s
        self.x = x_next
        self.k += 1


def _ned_velocity(x: np.ndarray) -> np.ndarray:
    # x in STATE_ORDER: u=0, w=1, θ=3, v=4, φ=7, ψ=8
    return body_to_ned(x[7], x[3], x[8], (x[0], x[4], x[1]))
