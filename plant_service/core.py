"""The plant core: sampled aircraft with held inputs, faults applied at sample boundaries.

Pure: no bus, no clock. The node drives it: `sample()` is what the sensors report at t = kT,
`advance(u)` integrates [kT, (k+1)T) with u held (zero-order hold).
"""

from __future__ import annotations

import math

import numpy as np

from ftc_bus.messages import PlantState
from plant_service.faults import FaultManager


class PlantCore:
    def __init__(self, model, faults: FaultManager, seed: int = 0):
        self.model = model
        self.faults = faults
        self.period_usec = int(round(model.period_s * 1e6))
        self.k = 0
        self.x = model.initial_state()
        self.u_held = np.array(model.u_trim, dtype=float)      # every plant input, at trim
        self._rng = np.random.default_rng(seed)                 # sensor noise, reproducible
        self._stuck: dict[str, float] = {}

    @property
    def time_usec(self) -> int:
        return self.k * self.period_usec

    def sample(self) -> PlantState:
        """Sensor readings at t = kT (faults due at kT applied first); the surface positions are
        those held over [(k−1)T, kT)."""
        self.faults.at_sample(self.time_usec)
        held = dict(zip(self.model.input_names, map(float, self.u_held)))   # surface position sensors
        # a model with surface position sensors of its own reports them; otherwise the held command
        readings = {**held, **self.model.sensors(self.x)}
        return PlantState(time_usec=self.time_usec, **self._corrupt(readings))

    def _corrupt(self, readings: dict) -> dict:
        """Sensor uncertainty (2.1.17) on the published channels; the true state is untouched."""
        active = self.faults.active.sensors
        for channel in list(self._stuck):
            if channel not in active:
                del self._stuck[channel]
        t = self.time_usec / 1e6
        for channel, (fault, onset_usec) in active.items():
            true = readings[channel]
            if fault.stuck:
                value = self._stuck.setdefault(channel, true)
            else:
                # z = k x + b + b_f sin(ω t) + drift (t − onset)
                value = (fault.gain * true + fault.bias + fault.signal_bias * math.sin(fault.signal_freq_radps * t)
                         + fault.drift_per_s * (t - onset_usec / 1e6))
            if fault.noise_std:
                value += fault.noise_std * self._rng.standard_normal()
            readings[channel] = value
        return readings

    def advance(self, u: np.ndarray | None = None) -> None:
        """Integrate one sample; u (model input order) is held, None holds the previous one."""
        if u is not None:
            self.u_held = np.asarray(u, dtype=float)
        self.x = self.model.step(self.x, self.u_held, self.faults.active)
        self.k += 1
