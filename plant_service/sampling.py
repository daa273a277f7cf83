"""Zero-order-hold sampling of a linear system, shared by every sampled model in the plant.

`zoh` is python-control's c2d(…, "zoh") bit for bit (tests/test_conditions.py), written out because
`import control` costs a service 1.4–2.0 s of start-up (measured); python-control has no sampling
with a fractional input delay (`zoh_with_delay`)."""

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


def with_servos(a: np.ndarray, b: np.ndarray, bandwidth_radps: float) -> tuple[np.ndarray, np.ndarray]:
    """The plant seen through a first-order servo per input, ṡ = ω (u − s), surfaces = s:
    state [x, s], input the servo commands."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = a, b
    aug[n:, n:] = -bandwidth_radps * np.eye(m)
    return aug, np.vstack([np.zeros((n, m)), bandwidth_radps * np.eye(m)])


def zoh_with_delay(a: np.ndarray, b: np.ndarray, period_s: float, delay_s: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH sampling of ẋ = a x + b u(t − τ), τ = d T + τ' (0 ≤ τ' < T), as a delay-free sampled system
    with the past commands as states: x(k+1) = Φ x(k) + Γ0 u(k−d) + Γ1 u(k−d−1),
    Γ0 = ∫0^{T−τ'} e^{as} ds b, Γ1 = e^{a(T−τ')} ∫0^{τ'} e^{as} ds b (Åström & Wittenmark, §2.3).
    State [x, u(k−1), …, u(k−d−1)] (only the lags needed), input u(k)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n, m = b.shape
    d, frac = divmod(delay_s, period_s)
    d = int(round(d))
    if abs(frac - period_s) < 1e-12:
        d, frac = d + 1, 0.0
    phi, gamma_whole = zoh(a, b, period_s)
    phi_rest, gamma0 = zoh(a, b, period_s - frac) if frac > 0 else (phi, gamma_whole)
    gamma1 = phi_rest @ zoh(a, b, frac)[1] if frac > 0 else np.zeros((n, m))
    lags = d + (1 if frac > 0 else 0)          # past commands to remember
    if lags == 0:
        return phi, gamma0
    size = n + lags * m
    A = np.zeros((size, size))
    B = np.zeros((size, m))
    A[:n, :n] = phi
    # x(k+1) gets Γ0 u(k−d) and Γ1 u(k−d−1); u(k−j) is held in block j (j = 1..lags)
    def block(j):
        return slice(n + (j - 1) * m, n + j * m)
    if d == 0:
        B[:n] = gamma0
    else:
        A[:n, block(d)] = gamma0
    if frac > 0:
        A[:n, block(d + 1)] = gamma1
    B[block(1)] = np.eye(m)                      # u(k−1) ← u(k)
    for j in range(2, lags + 1):
        A[block(j), block(j - 1)] = np.eye(m)    # u(k−j) ← u(k−j+1)
    return A, B
