"""Adaptive state estimators of dissertation §11.3.2, in discrete time (pure, no I/O).

The text gives them in continuous time, (11.3.13)–(11.3.19) and (11.3.32)–(11.3.35):
    ẋm = Am xm + (Â − Am) x + B̂ u + f̂0,   em = xm − x,   Â̇ = −Γ P em xᵀ, …
The detector service sees samples, so it runs their discrete-time counterpart on the sampled
plant Δx(k+1) = A Δx(k) + B Δu(k) + f0 (7.1.5):

    x̂(k+1) = Am x̂(k) + (Â(k) − Am) Δx(k) + B̂(k) Δu(k) + f̂0(k)        [discrete (11.3.13)]
    em(k)   = x̂(k) − Δx(k)                                               [(11.3.16)]
    ⇒ em(k+1) = Am em(k) + Θ̃ᵀ(k) φ(k),   φ = [Δx; Δu; 1],  Θ = [Â B̂ f̂0]ᵀ

with Am = am·I, 0 ≤ am < 1. The estimation error ε(k+1) = em(k+1) − Am em(k) = Θ̃ᵀ(k) φ(k) is
measurable, and the normalised-gradient law

    Θ(k+1) = Θ(k) − Γ φ(k) εᵀ(k+1) / m²(k),   m²(k) = 1 + φᵀ(k) Γ φ(k),   Γ = Γᵀ > 0

replaces (11.3.17)–(11.3.19): with V = tr(Θ̃ᵀ Γ⁻¹ Θ̃) it gives V(k+1) − V(k) ≤ −εᵀε/m², the
discrete analogue of (11.3.23) and (11.3.36), so em → 0 whenever the model structure can
represent the plant (Props. 11.3.1 and 11.3.3). The P weighting of the continuous law is not
needed in this form (the error enters through ε, not through a Lyapunov equation). Γ is diagonal,
μ / scale², with per-signal nominal amplitudes, so that ft/s and rad/s channels adapt alike.
"""

from __future__ import annotations

import numpy as np


class AdaptiveStateEstimator:
    """One estimator over a block of states driven by a block of inputs (plus the offset f̂0)."""

    def __init__(self, state_index, input_index, theta0: np.ndarray, regressor_scale: np.ndarray,
                 am: float, mu: float, gain: np.ndarray | None = None):
        if not 0.0 <= am < 1.0:
            raise ValueError(f"Am = am·I needs 0 <= am < 1 for a stable discrete residual model, got {am}")
        if not mu > 0:
            raise ValueError(f"adaptation gain mu must be > 0, got {mu}")
        self.state_index = np.asarray(state_index)
        self.input_index = np.asarray(input_index)
        self.theta = np.array(theta0, dtype=float)          # (n_block + m_block + 1) × n_block
        scale = np.asarray(regressor_scale, dtype=float)
        self.gamma = mu * np.diag(1.0 / scale ** 2) if gain is None else mu * np.asarray(gain, dtype=float)
        self.am = float(am)
        self._phi_prev: np.ndarray | None = None
        self._x_pred: np.ndarray | None = None
        self._em_prev = np.zeros(len(self.state_index))

    def regressor(self, dx: np.ndarray, du: np.ndarray) -> np.ndarray:
        return np.concatenate([dx[self.state_index], du[self.input_index], [1.0]])

    def step(self, dx: np.ndarray, du: np.ndarray) -> np.ndarray:
        """Take Δx(k) and the Δu(k) held over [kT, (k+1)T); return the residual em(k)."""
        x = dx[self.state_index]
        if self._x_pred is None:
            em = np.zeros_like(x)                           # x̂(0) = Δx(0)
        else:
            em = self._x_pred - x                           # em(k) = x̂(k) − Δx(k)
            epsilon = em - self.am * self._em_prev          # ε(k) = em(k) − Am em(k−1)
            phi = self._phi_prev
            gphi = self.gamma @ phi
            m2 = 1.0 + phi @ gphi
            # Θ(k) = Θ(k−1) − Γ φ(k−1) εᵀ(k) / m²(k−1)
            self.theta -= np.outer(gphi, epsilon) / m2
        phi = self.regressor(dx, du)
        # x̂(k+1) = Am em(k) + Θᵀ(k) φ(k)   (= Am x̂ + (Â − Am) Δx + B̂ Δu + f̂0)
        self._x_pred = self.am * em + self.theta.T @ phi
        self._phi_prev = phi
        self._em_prev = em
        return em

    def model(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Current (Â, B̂, f̂0) of this block."""
        nx, nu = len(self.state_index), len(self.input_index)
        return self.theta[:nx].T.copy(), self.theta[nx:nx + nu].T.copy(), self.theta[-1].copy()


def initial_parameters(A: np.ndarray, B: np.ndarray, state_index, input_index) -> np.ndarray:
    """Θ(0) from the nominal sampled model restricted to a block: [A_blockᵀ; B_blockᵀ; 0]."""
    si, ui = np.asarray(state_index), np.asarray(input_index)
    return np.vstack([A[np.ix_(si, si)].T, B[np.ix_(si, ui)].T, np.zeros((1, len(si)))])


class DetectorModel:
    """A set of block estimators that together predict the whole state; residual em ∈ Rⁿ."""

    def __init__(self, blocks: list[AdaptiveStateEstimator], n_states: int):
        self.blocks = blocks
        self.n_states = n_states

    def step(self, dx: np.ndarray, du: np.ndarray) -> np.ndarray:
        em = np.zeros(self.n_states)
        for block in self.blocks:
            em[block.state_index] = block.step(dx, du)
        return em


def healthy_model(A, B, blocks, regressor_scale_x, regressor_scale_u, am, mu) -> DetectorModel:
    """Detector 1, the block-decoupled model (11.3.13): one estimator per (states, inputs) block."""
    estimators = []
    for states, inputs in blocks:
        scale = np.concatenate([np.asarray(regressor_scale_x)[states], np.asarray(regressor_scale_u)[inputs], [1.0]])
        estimators.append(AdaptiveStateEstimator(states, inputs, initial_parameters(A, B, states, inputs),
                                                 scale, am, mu))
    return DetectorModel(estimators, A.shape[0])


def damaged_model(A, B, regressor_scale_x, regressor_scale_u, am, mu) -> DetectorModel:
    """Detector 2, the fully coupled model (11.3.32): one estimator over all states and inputs."""
    n, m = B.shape
    return healthy_model(A, B, [(list(range(n)), list(range(m)))], regressor_scale_x, regressor_scale_u, am, mu)
