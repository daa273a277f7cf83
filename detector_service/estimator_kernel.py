"""The normalised-gradient predictor's sample (estimators.NormalizedGradientPredictor), compiled
(numba, cached on disk). Its products are NumPy's (np.dot: the same BLAS calls as the class's `@`
made before it was compiled), so that a flight gives the same residuals, to the bit."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def gradient_step(theta, gamma, am, mask, beta, direction_gain, started, x_pred, em_prev, phi_prev, d_prev,
                  d_prev_sq, x, phi, directions):
    """em(k) = x̂(k) − x(k) (0 at the first sample), the law's update from ε(k) = em(k) − Am em(k−1)
    on the previous regressor φ(k−1) and directions D(k−1) (‖D‖²_F = d_prev_sq), then the prediction
    x̂(k+1) = Am em(k) + Θᵀ φ(k) + D(k) β. Θ and β are updated in place; returns (em(k), x̂(k+1))."""
    if not started:
        em = np.zeros_like(x)                                # x̂(0) = x(0)
    else:
        em = x_pred - x
        epsilon = em - am * em_prev
        gphi = np.dot(gamma, phi_prev)
        m2 = 1.0 + np.dot(phi_prev, gphi) + direction_gain * d_prev_sq
        theta -= mask * (np.outer(gphi, epsilon) / m2)
        if d_prev.shape[1] > 0:
            beta -= direction_gain * np.dot(d_prev.T, epsilon) / m2
    prediction = am * em + np.dot(theta.T, phi)
    if directions.shape[1] > 0:
        prediction = prediction + np.dot(directions, beta)
    return em, prediction
