"""Many scalar linear filters run as one LTI system (pure): the continuous-time adaptive laws of
chapters 3-4 and 6 filter dozens of signals through a few transfer functions (h(s), ξm,i(s)h(s),
Wm,i(s)). Stacking them gives one state vector z and

    ż = F z + G v,   y = H z + J v,

where filter j maps input v[j] to output y[j]. Inputs and outputs are addressed by group name, a
group being consecutive filters (e.g. "zeta": h(s) on each entry of ω)."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import linalg


def repeated_pole(pole: float, degree: int) -> np.ndarray:
    """The monic polynomial (s + pole)^degree, highest power first."""
    return np.poly(-pole * np.ones(degree))


class FilterBank:
    """Groups of scalar filters num(s)/den(s) (proper), in the order given."""

    def __init__(self, groups: list[tuple[str, list[tuple[Any, Any]]]]):
        """groups: (name, [(numerator, denominator) coefficients, highest power first])."""
        from scipy import signal      # here, not at import: scipy.signal costs a service 0.8 s of start-up
        blocks: list = []
        self.group: dict[str, slice] = {}
        for name, transfer_functions in groups:
            self.group[name] = slice(len(blocks), len(blocks) + len(transfer_functions))
            blocks += [signal.tf2ss(num, den) for num, den in transfer_functions]
        self.F = linalg.block_diag(*(b[0] for b in blocks)) if blocks else np.zeros((0, 0))
        self.size, count = self.F.shape[0], len(blocks)
        self.G, self.H, self.J = np.zeros((self.size, count)), np.zeros((count, self.size)), np.zeros(count)
        self._states, row = [], 0
        for j, (_, Gb, Hb, Jb) in enumerate(blocks):
            size = Gb.shape[0]
            self.G[row:row + size, j], self.H[j, row:row + size], self.J[j] = Gb[:, 0], Hb[0], Jb[0, 0]
            self._states.append(np.arange(row, row + size))
            row += size
        self.inputs = count

    def output(self, name: str, z: np.ndarray, v_group: np.ndarray | float = 0.0) -> np.ndarray:
        """The group's outputs at filter state z; v_group its current inputs (needed only where a
        filter is biproper, i.e. has a feedthrough)."""
        s = self.group[name]
        return self.H[s] @ z + self.J[s] * v_group

    def derivative(self, z: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self.F @ z + self.G @ v

    def steady(self, z: np.ndarray, name: str, outputs: np.ndarray) -> np.ndarray:
        """z with each filter of the group at the equilibrium whose output is outputs[i] for a
        constant input (its other filters untouched); each needs a nonzero DC gain."""
        z = z.copy()
        for j, value in zip(range(*self.group[name].indices(self.inputs)), outputs):
            idx = self._states[j]
            per_unit = -np.linalg.solve(self.F[np.ix_(idx, idx)], self.G[idx, j])
            z[idx] = per_unit * (value / (self.H[j, idx] @ per_unit + self.J[j]))
        return z
