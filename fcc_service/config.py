"""What the FCC flies (typed, checked by ftc_stack.scenario when a scenario is read): the loop (inputs,
outputs, law), the law's tunables and the reference r(kT)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fcc_service.controller import LoopConfig
from fcc_service.mrac import MracConfig
from ftc_bus.lockstep import RunConfig

REFERENCE_CHANNELS = ("theta", "psi", "phi")     # the FCC's outputs 1, 2, 3, in this order


@dataclass(frozen=True)
class Reference:
    """r(kT) per output channel, in rad: offset + Σ A·sin(ω t + φ) + Σ steps + Σ doublets."""

    sinusoids: tuple[tuple[tuple[float, float, float], ...], ...]
    offsets: tuple[float, ...]
    steps: tuple[tuple[tuple[float, float], ...], ...] = ()            # (amplitude_rad, at_s)
    doublets: tuple[tuple[tuple[float, float, float], ...], ...] = ()  # (amplitude_rad, start_s, width_s)

    def at(self, t_s: float) -> np.ndarray:
        n = len(self.offsets)
        steps = self.steps or ((),) * n
        doublets = self.doublets or ((),) * n
        return np.array([off + sum(a * math.sin(w * t_s + p) for a, w, p in chan)
                         + sum(a for a, t0 in st if t_s >= t0)
                         + sum(a if t0 <= t_s < t0 + w else -a if t0 + w <= t_s < t0 + 2 * w else 0.0
                               for a, t0, w in db)
                         for chan, off, st, db in zip(self.sinusoids, self.offsets, steps, doublets)])

    def amplitude(self) -> np.ndarray:
        """Largest component per channel (the scale of '1 % of the reference'): sinusoid, step or
        doublet amplitude, or the constant offset."""
        n = len(self.offsets)
        return np.array([max([abs(a) for a, *_ in (*chan, *st, *db)] + [abs(off)])
                         for chan, off, st, db in zip(self.sinusoids, self.offsets, self.steps or ((),) * n,
                                                      self.doublets or ((),) * n)])


@dataclass(frozen=True)
class FccNodeConfig:
    run: RunConfig
    loop: LoopConfig
    law: MracConfig                    # the discrete law's tunables ([fcc]); the others' sit in loop
    reference: Reference
