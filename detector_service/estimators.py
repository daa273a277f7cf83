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


class NormalizedGradientPredictor:
    """The one-step predictor and its law, for any regressor: x̂(k+1) = Am em(k) + Θᵀ φ(k) + D(k) β,
    em = x̂ − x, ε(k) = em(k) − Am em(k−1) = Θ̃ᵀ φ(k−1) + D(k−1) β̃, and

        Θ(k) = Θ(k−1) − M ⊙ Γ φ(k−1) εᵀ(k) / m²,   β(k) = β(k−1) − γβ Dᵀ(k−1) ε(k) / m²,
        m² = 1 + φᵀ Γ φ + γβ ‖D‖²_F,

    so that V = tr(Θ̃ᵀ Γ⁻¹ Θ̃) + β̃ᵀβ̃ / γβ does not grow (the normalisation bounds the step). M is a 0/1
    mask of structural zeros (parameters known to be 0 are not estimated); D, one column per
    scalar parameter β_i that enters along a known direction (chapter 12's structured bias terms)."""

    def __init__(self, theta0: np.ndarray, gamma: np.ndarray, am: float, mask: np.ndarray | None = None,
                 n_directions: int = 0, direction_gain: float = 1.0):
        if not 0.0 <= am < 1.0:
            raise ValueError(f"Am = am·I needs 0 <= am < 1 for a stable discrete residual model, got {am}")
        self.theta = np.array(theta0, dtype=float)          # p × n
        self.gamma = np.ascontiguousarray(gamma, dtype=float)
        self.mask = None if mask is None else np.asarray(mask, dtype=float)
        self._mask = np.ones_like(self.theta) if mask is None else np.ascontiguousarray(self.mask)
        self.beta = np.zeros(n_directions)
        self.direction_gain = float(direction_gain)
        self.am = float(am)
        self._no_directions = np.zeros((self.theta.shape[1], 0))
        self._phi_prev = np.zeros(self.theta.shape[0])
        self._d_prev, self._d_prev_sq = self._no_directions, 0.0
        self._x_pred: np.ndarray | None = None
        self._em_prev = np.zeros(self.theta.shape[1])

    def step(self, x: np.ndarray, phi: np.ndarray, directions: np.ndarray | None = None) -> np.ndarray:
        """Take x(k) and the regressor φ(k) (and D(k)) that predict x(k+1); return em(k) (the law
        of the class docstring, compiled: estimator_kernel.gradient_step)."""
        from detector_service import estimator_kernel

        x = np.ascontiguousarray(x, dtype=float)
        phi = np.ascontiguousarray(phi, dtype=float)
        d = self._no_directions if directions is None else np.ascontiguousarray(directions, dtype=float)
        started = self._x_pred is not None
        em, self._x_pred = estimator_kernel.gradient_step(
            self.theta, self.gamma, self.am, self._mask, self.beta, self.direction_gain, started,
            self._x_pred if started else x, self._em_prev, self._phi_prev, self._d_prev, self._d_prev_sq, x, phi, d)
        self._phi_prev, self._d_prev, self._em_prev = phi, d, em
        self._d_prev_sq = 0.0 if directions is None else float(np.sum(d * d))
        return em


class LeastSquaresPredictor:
    """The same predictor with the normalised least-squares law (Tao, Adaptive Control Design and
    Analysis, 2003, §3.6: the same guarantees as the gradient law, with Γ replaced by the covariance
    P(k)) over every free parameter at once: θ = [vec of the unmasked entries of Θ; β], the
    prediction x̂(k+1) = Am em(k) + H(k) θ (H holds φ in each output's row and the columns of D),

        S = λ I + H P Hᵀ,  θ(k) = θ(k−1) − P Hᵀ S⁻¹ ε(k),  P(k) = (P − P Hᵀ S⁻¹ H P) / λ,

    P(0) = Γ, reset to Γ when its trace passes 10 tr Γ (forgetting with too little excitation).
    Why: the gradient law's time constant is set by the regressor's least excited direction (on the
    §12.3 loop, known signals and states nearly collinear: minutes); least squares does not care."""

    def __init__(self, theta0: np.ndarray, gamma: float, am: float, forgetting: float,
                 mask: np.ndarray | None = None, n_directions: int = 0):
        if not 0.0 <= am < 1.0 or not 0.0 < forgetting <= 1.0 or not gamma > 0:
            raise ValueError(f"least squares needs 0 <= am < 1, 0 < forgetting <= 1, gamma > 0; got {am}, "
                             f"{forgetting}, {gamma}")
        theta0 = np.asarray(theta0, dtype=float)
        self.shape = theta0.shape                            # p × n
        free = np.ones(self.shape, bool) if mask is None else np.asarray(mask, bool)
        self._rows, self._outputs = np.nonzero(free)         # (regressor row, output) of each free entry
        self.params = np.concatenate([theta0[self._rows, self._outputs], np.zeros(n_directions)])
        self._n_theta = len(self._rows)
        self.gamma0, self.forgetting, self.am = float(gamma), float(forgetting), float(am)
        self.P = self.gamma0 * np.eye(len(self.params))
        self._H_prev: np.ndarray | None = None
        self._x_pred: np.ndarray | None = None
        self._em_prev = np.zeros(self.shape[1])

    @property
    def theta(self) -> np.ndarray:
        out = np.zeros(self.shape)
        out[self._rows, self._outputs] = self.params[:self._n_theta]
        return out

    @property
    def beta(self) -> np.ndarray:
        return self.params[self._n_theta:]

    def _regressor(self, phi: np.ndarray, directions: np.ndarray | None) -> np.ndarray:
        H = np.zeros((self.shape[1], len(self.params)))
        H[self._outputs, np.arange(self._n_theta)] = phi[self._rows]
        if directions is not None:
            H[:, self._n_theta:] = directions
        return H

    def step(self, x: np.ndarray, phi: np.ndarray, directions: np.ndarray | None = None) -> np.ndarray:
        if self._x_pred is None:
            em = np.zeros_like(x)
        else:
            em = self._x_pred - x
            epsilon = em - self.am * self._em_prev
            H, lam = self._H_prev, self.forgetting
            assert H is not None                        # set with the first prediction
            PHt = self.P @ H.T
            gain = np.linalg.solve(lam * np.eye(len(H)) + H @ PHt, PHt.T).T      # P Hᵀ S⁻¹
            self.params -= gain @ epsilon
            self.P = (self.P - gain @ PHt.T) / lam
            if np.trace(self.P) > 10.0 * self.gamma0 * len(self.params):
                self.P = self.gamma0 * np.eye(len(self.params))
        H = self._regressor(phi, directions)
        self._x_pred = self.am * em + H @ self.params
        self._H_prev, self._em_prev = H, em
        return em


class AdaptiveStateEstimator:
    """One estimator over a block of states driven by a block of inputs (plus the offset f̂0)."""

    def __init__(self, state_index, input_index, theta0: np.ndarray, regressor_scale: np.ndarray,
                 am: float, mu: float, gain: np.ndarray | None = None):
        if not mu > 0:
            raise ValueError(f"adaptation gain mu must be > 0, got {mu}")
        self.state_index = np.asarray(state_index)
        self.input_index = np.asarray(input_index)
        scale = np.asarray(regressor_scale, dtype=float)
        gamma = mu * np.diag(1.0 / scale ** 2) if gain is None else mu * np.asarray(gain, dtype=float)
        self.predictor = NormalizedGradientPredictor(theta0, gamma, am)

    @property
    def theta(self) -> np.ndarray:
        return self.predictor.theta                         # (n_block + m_block + 1) × n_block

    def regressor(self, dx: np.ndarray, du: np.ndarray) -> np.ndarray:
        return np.concatenate([dx[self.state_index], du[self.input_index], [1.0]])

    def step(self, dx: np.ndarray, du: np.ndarray) -> np.ndarray:
        """Take Δx(k) and the Δu(k) held over [kT, (k+1)T); return the residual em(k)
        (x̂(k+1) = Am em(k) + Θᵀ(k) φ(k) = Am x̂ + (Â − Am) Δx + B̂ Δu + f̂0)."""
        return self.predictor.step(dx[self.state_index], self.regressor(dx, du))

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
