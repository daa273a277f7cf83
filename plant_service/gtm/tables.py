"""Multilinear table look-up as GTM_DesignSim does it (AERO_MODEL.md §2).

A table has one breakpoint vector per leading dimension and returns its trailing coefficient
dimension whole. Outside the grid it extrapolates linearly from the end interval (`extrapolate`),
or holds the edge value (`hold`, used for dC6_damage.bas, ddscale and the damaged-path rate tables).
"""

from __future__ import annotations

from bisect import bisect_right

import numpy as np


class Table:
    def __init__(self, axes: list[np.ndarray], data: np.ndarray, hold: bool = False, name: str = ""):
        self.axes = [np.asarray(a, dtype=float) for a in axes]
        self._breakpoints = [a.tolist() for a in self.axes]    # bisect on lists: fast for short axes
        self.data = np.asarray(data, dtype=float)
        self.hold = hold
        self.name = name
        shape = tuple(len(a) for a in self.axes)
        if self.data.shape[:len(shape)] != shape:
            raise ValueError(f"table {name}: data shape {self.data.shape} does not start with axes {shape}")
        for a in self.axes:
            if len(a) < 2 or np.any(np.diff(a) <= 0):
                raise ValueError(f"table {name}: breakpoints must be increasing, at least two")

    def __call__(self, *point: float) -> np.ndarray:
        """Value at `point` (one coordinate per axis): the trailing dimension, interpolated."""
        index, weights = [], []
        for a, x in zip(self._breakpoints, point):
            i = min(max(bisect_right(a, x) - 1, 0), len(a) - 2)
            t = (x - a[i]) / (a[i + 1] - a[i])
            if self.hold:
                t = min(max(t, 0.0), 1.0)
            index.append(slice(i, i + 2))
            weights.append(t)
        block = self.data[tuple(index)]            # the 2 × 2 × … cell around the point
        for t in weights:                          # contract one axis at a time: (1 − t)·lo + t·hi
            block = block[0] + t * (block[1] - block[0])
        return block
