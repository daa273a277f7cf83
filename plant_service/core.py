"""The plant core: sampled aircraft with held inputs, faults applied at sample boundaries.

Pure: no bus, no clock. The node drives it: `sample()` is what the sensors report at t = kT,
`advance(u)` integrates [kT, (k+1)T) with u held (zero-order hold).
"""

from __future__ import annotations

import math

import numpy as np

from ftc_bus.messages import TRUTH_FIELDS, PlantState
from plant_service.faults import FaultManager


class PlantCore:
    def __init__(self, model, faults: FaultManager, seed: int = 0, redundant_sensors: dict | None = None,
                 sensor_noise: dict | None = None):
        """redundant_sensors: channel -> weights αi (> 0, Σ = 1) of its redundant sensors "channel#i",
        fused as z = Σ αi zi (§2.1, Remark 12.1.1); each copy can fail on its own.
        sensor_noise: channel -> σ of white measurement noise, always on (seeded)."""
        self.model = model
        self.faults = faults
        self.period_usec = int(round(model.period_s * 1e6))
        self.k = 0
        self.x = model.initial_state()
        self.u_held = np.array(model.u_trim, dtype=float)      # every plant input, at trim
        self._rng = np.random.default_rng(seed)                 # sensor noise, reproducible
        self._stuck: dict[str, float] = {}
        self.redundant_sensors = {c: tuple(map(float, w)) for c, w in (redundant_sensors or {}).items()}
        for channel, weights in self.redundant_sensors.items():
            if not weights or min(weights) <= 0 or abs(sum(weights) - 1.0) > 1e-9:
                raise ValueError(f"redundant sensors of {channel}: weights must be > 0 and sum to 1, got {weights}")
        self.sensor_noise = dict(sorted((sensor_noise or {}).items()))
        channels = set(PlantState.channels())
        unknown = set(self.sensor_noise) - channels
        if unknown:
            raise ValueError(f"sensor noise on unknown channels {sorted(unknown)}")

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
        truth = tuple(readings[name] for name in TRUTH_FIELDS)
        return PlantState(time_usec=self.time_usec, **self._corrupt(readings), truth=truth)

    def _corrupt(self, readings: dict) -> dict:
        """Sensor uncertainty (2.1.17) on the published channels; the true state is untouched."""
        active = self.faults.active.sensors
        for name in list(self._stuck):
            if name not in active:
                del self._stuck[name]
        t = self.time_usec / 1e6
        for channel, weights in self.redundant_sensors.items():
            true = readings[channel]
            # weighted vote z = Σ αi zi over the redundant sensors (§2.1)
            readings[channel] = sum(w * self._measure(f"{channel}#{i}", true, t)
                                    for i, w in enumerate(weights, start=1))
        for name in active:
            if name in readings:
                readings[name] = self._measure(name, readings[name], t)
        for name, sigma in self.sensor_noise.items():
            readings[name] += sigma * self._rng.standard_normal()
        return readings

    def _measure(self, name: str, true: float, t: float) -> float:
        """One sensor's reading of `true` under its active fault, if any."""
        if name not in self.faults.active.sensors:
            return true
        fault, onset_usec = self.faults.active.sensors[name]
        if fault.stuck:
            value = self._stuck.setdefault(name, true)
        else:
            # z = k x + b + b_f sin(ω t) + drift (t − onset)
            value = (fault.gain * true + fault.bias + fault.signal_bias * math.sin(fault.signal_freq_radps * t)
                     + fault.drift_per_s * (t - onset_usec / 1e6))
        if fault.noise_std:
            value += fault.noise_std * self._rng.standard_normal()
        return value

    def advance(self, u: np.ndarray | None = None) -> None:
        """Integrate one sample; u (model input order) is held, None holds the previous one."""
        if u is not None:
            self.u_held = np.asarray(u, dtype=float)
        self.x = self.model.step(self.x, self.u_held, self.faults.active)
        self.k += 1
