"""Zero-order-hold sampling of a linear system, shared by every sampled model in the plant."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm


def zoh(a: np.ndarray, b: np.ndarray, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """ẋ = a x + b u with u held over the period: x(k+1) = e^{aT} x(k) + ∫0^T e^{aτ} dτ b u(k),
    by the exponential of the augmented matrix [[a, b], [0, 0]]. b may be a vector or a matrix."""
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.asarray(b, dtype=float)
    b2 = b.reshape(a.shape[0], -1)
    n, m = b2.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = a, b2
    phi = expm(aug * period_s)
    return phi[:n, :n], phi[:n, n:].reshape(b.shape)
