"""The interface every control law of the FCC implements, and the pieces they share.

A law maps the state perturbation Δx(k) and the reference r(k) to the perturbation command Δu(k)
(`step`), with M outputs tracked by M inputs. What the flight controller (controller.py), the
operator's parameters (parameters.py) and the checkpoint (checkpoint.py) use of it:

    step(Δx, r) -> MracStep    one sample: the command, the tracking error, the reference model's
                               output, the estimation error ε and the normalisation m²
    reengage(Δy)               take control back after a gap, keeping the adaptive parameters
    parameter_norms()          ‖Θ‖, ‖Ψ‖ (the high-frequency-gain estimate), ‖θ2…θM‖ for the status
    adapt                      False: the parameters are held where they are (FTC_ADAPT)
    scale_adaptation(s)        the adaptation gain at s × its design value (FTC_GAMMA_SCL, 0 < s ≤ 1
                               keeps the laws' bounds, e.g. 0 < Ds S Ds < 2I of (7.3.23))
    set_mode(i)                the operating point in effect (chapter 10's χ; one mode elsewhere)

The continuous-time laws (chapters 3-6, 8-10: ContinuousTimeLaw) also share their filter bank's
restart and the extrapolation of Δy through the sample.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from fcc_service import design


@dataclass
class MracStep:
    du: np.ndarray            # Δu(k) commanded (perturbation), the law's output
    e: np.ndarray             # e(k) = y(k) − ym(k), perturbation outputs (rad)
    ym: np.ndarray            # Δym(k) (perturbation reference-model output)
    epsilon: np.ndarray       # ε(k)
    m2: float                 # m²(k)


class ControlLaw(ABC):
    M: int                                  # outputs tracked (= inputs driven)
    a: np.ndarray                           # the reference model's parameters ai (its poles)
    adapt: bool = True
    ADAPTATION_GAIN = "Ds"                  # the attribute scale_adaptation scales from its "<name>_design"

    @abstractmethod
    def step(self, dx: np.ndarray, r: np.ndarray) -> MracStep:
        """Sample k: Δx(k), r(k) in, Δu(k) out (and the law's state advanced to k + 1)."""

    @abstractmethod
    def reengage(self, output_offset: np.ndarray) -> None:
        """After a gap in the samples (the FCC was down and the plant flew on without it): restart
        the signal histories, keep the adaptive parameters, start the reference model from the
        measured output Δy = output_offset (bumpless). The stack's choice: the dissertation has
        no restart."""

    def current_parameters(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Θ, Ψ, θ-lower) in use now, for parameter_norms."""
        return self.Theta, self.Psi, self.theta_lower          # type: ignore[attr-defined]

    def parameter_norms(self) -> dict:
        theta, psi, lower = self.current_parameters()
        return {"theta_norm": float(np.linalg.norm(theta)), "psi_norm": float(np.linalg.norm(psi)),
                "theta2_norm": design.lower_norm(lower)}

    def scale_adaptation(self, scale: float) -> None:
        setattr(self, self.ADAPTATION_GAIN, getattr(self, f"{self.ADAPTATION_GAIN}_design") * scale)

    def set_mode(self, mode: int) -> None:
        """The operating point in effect (chapter 10's mode indicator χ, scheduled by the
        controller): a law designed for one operating point has the one mode, 0."""
        if mode != 0:
            raise ValueError(f"{type(self).__name__} has one mode, not mode {mode}")


class ContinuousTimeLaw(ControlLaw):
    """A law of ordinary differential equations, integrated over each sample with the inputs held:
    its filters' state `z` in `filters` (filter_bank.FilterBank), the reference models among them."""

    z: np.ndarray
    period_s: float
    degrees: list[int]                      # relative degrees ρi: Wm,i = 1/(s + ai)^ρi
    _dy_last: np.ndarray | None = None

    def reengage(self, output_offset: np.ndarray) -> None:
        """Filters restart from zero, the reference models from Δy."""
        self.z = self.filters.steady(np.zeros_like(self.z), "ym",       # type: ignore[attr-defined]
                                     np.asarray(output_offset, dtype=float))
        self._dy_last = None

    def dy_slope(self, dy: np.ndarray) -> np.ndarray:
        """dΔy/dt through the coming sample, extrapolated from the last two samples (0 at the first
        and after a restart): the output-feedback filters F(s)[Δy] are fed Δy(k) + slope·t inside the
        sample rather than a held Δy (docs/theory.md, "Readings chosen")."""
        slope = np.zeros(self.M) if self._dy_last is None else (dy - self._dy_last) / self.period_s
        self._dy_last = dy
        return slope
