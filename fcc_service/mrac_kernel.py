"""One sample of the discrete-time MRAC of §7.3, compiled (numba, cached on disk): the equations
that `mrac.DiscreteMRAC` documents, in its order, on its arrays (updated in place). The class keeps
the design, the checks and the bookkeeping; the arithmetic is here, once.

The products are NumPy's (np.dot: the same BLAS calls as the class's `@` made before it was
compiled) and the sums run in NumPy's order, so that a flight gives the same numbers, to the bit,
as the uncompiled law did.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _channel_sigma(offset, by_column, sigma0, sigma_m0):
    """Switching σ per channel (mrac.DiscreteMRAC._sigma): σ0 · clip(‖slice i‖ / M0,i − 1, 0, 1), the
    slices columns (by_column) or rows of offset = P − P(0)."""
    rows, cols = offset.shape
    channels = cols if by_column else rows
    sigma = np.empty(channels)
    for i in range(channels):
        total = 0.0
        for j in range(rows if by_column else cols):
            v = offset[j, i] if by_column else offset[i, j]
            total += v * v
        sigma[i] = sigma0 * min(max(np.sqrt(total) / sigma_m0[i] - 1.0, 0.0), 1.0)
    return sigma


@njit(cache=True)
def _update(Theta, Psi, theta_lower, epsilon, ebar, zeta, xi, m2, Ds, Gamma, gamma_theta, row_weights, sigma0,
            sigma_m0, Theta0, Psi0, theta_lower0, held_rows, projection_radius):
    """The adaptive laws (7.3.22)–(7.3.24) with switching-σ leakage (σ0 > 0), the held rows of Θ,
    then the projection of Θ onto ‖Θ − Θ(0)‖_F ≤ projection_radius (> 0)."""
    p, M = Theta.shape
    leak_theta = np.zeros((p, M))
    leak_psi = np.zeros((M, M))
    leak_lower = np.zeros((M, M))
    if sigma0 > 0:
        offset = Theta - Theta0
        s = _channel_sigma(offset, True, sigma0, sigma_m0)
        for j in range(p):
            for i in range(M):
                leak_theta[j, i] = offset[j, i] * (s[i] * abs(Ds[i, i]))
        offset = Psi - Psi0
        s = _channel_sigma(offset, False, sigma0, sigma_m0)
        for i in range(M):
            for j in range(M):
                leak_psi[i, j] = s[i] * offset[i, j]
        offset = theta_lower - theta_lower0
        s = _channel_sigma(offset, False, sigma0, sigma_m0)
        for i in range(M):
            for j in range(M):
                leak_lower[i, j] = s[i] * offset[i, j]
    # θi(k+1) = θi(k) − Γθi (εi ηi / m² + σs (θi − θi(0))),  Γθi = γθ I                  (7.3.22)
    for i in range(1, M):
        for j in range(i):
            theta_lower[i, j] -= gamma_theta * (ebar[j] * epsilon[i] / m2 + leak_lower[i, j])
    # Θᵀ(k+1) = Θᵀ(k) − (Ds ε ζᵀ / m² + σs |Ds| (Θ − Θ(0))ᵀ) Γζ                          (7.3.23)
    # (the leak takes the gain magnitudes γi, not the signs of Ds: those belong to the error term)
    # Γζ = diag(row_weights) is the stack's, not the text's (Γζ = I there): a gradient law with a
    # positive-definite gain on the regressor side; with 0 < Γζ ≤ I, ζᵀΓζζ ≤ ζᵀζ < m², so the
    # step bound 0 < Ds S Ds < 2I of the proof still holds.
    for j in range(p):
        for i in range(M):
            gradient = 0.0
            for k in range(M):
                gradient += zeta[j] * epsilon[k] * Ds[k, i]
            Theta[j, i] -= row_weights[j] * (gradient / m2 + leak_theta[j, i])
    # Ψ(k+1) = Ψ(k) − Γ (ε ξᵀ / m² + σs (Ψ − Ψ(0)))                                     (7.3.24)
    step = np.empty((M, M))
    for i in range(M):
        for j in range(M):
            step[i, j] = epsilon[i] * xi[j] / m2 + leak_psi[i, j]
    for i in range(M):
        for j in range(M):
            total = 0.0
            for k in range(M):
                total += Gamma[i, k] * step[k, j]
            Psi[i, j] -= total
    for j in held_rows:
        Theta[j, :] = Theta0[j, :]
    if projection_radius > 0:
        offset = (Theta - Theta0).ravel()
        norm = np.sqrt(np.dot(offset, offset))
        if norm > projection_radius:
            Theta[:, :] = Theta0 + (Theta - Theta0) * (projection_radius / norm)


@njit(cache=True)
def step(dx, r, C, a, c, Theta, Psi, theta_lower, zeta_line, phi_line, r_line, ym, e_prev, ebar_prev, adapt,
         dead_zone, Ds, Gamma, gamma_theta, row_weights, sigma0, sigma_m0, Theta0, Psi0, theta_lower0, held_rows,
         projection_radius):
    """One sample (mrac.DiscreteMRAC.step): Δx(k), r(k) in; returns Δu(k), e(k), Δym(k), ε(k), m²(k)
    and whether the parameters were updated (False inside the dead zone). Θ, Ψ, θ-lower, the filter
    lines (rows oldest first: h(z)'s ρ − 1 sample delay, the first-order state last), Δym and the
    previous e, ē are advanced to k + 1 in place."""
    M = C.shape[0]
    # e(k) = C Δx(k) − Δym(k)
    e = np.dot(C, dx) - ym
    # ē(k) = −c ē(k−1) + e(k) + ai e(k−1)                                                (7.3.16)
    ebar = -c * ebar_prev + e + a * e_prev
    zeta, phi = zeta_line[0].copy(), phi_line[0]
    # ξ(k) = Θᵀ(k) ζ(k) − h(z)[Θᵀω](k)                                                   (7.3.20)
    xi = np.dot(Theta.T, zeta) - phi
    # ε(k) = [0, θ2ᵀη2, …]ᵀ + Ψ ξ + ē,  ηi = ē[:i−1]                                      (7.3.19)
    epsilon = np.dot(np.tril(theta_lower, -1), ebar) + np.dot(Psi, xi) + ebar
    # m²(k) = 1 + ζᵀζ + ξᵀξ + Σi ηiᵀηi
    eta_sum = 0.0
    for i in range(1, M):
        eta_sum += np.dot(ebar[:i], ebar[:i])
    m2 = 1.0 + np.dot(zeta, zeta) + np.dot(xi, xi) + eta_sum
    # Δu(k) = Θᵀ(k) ω(k),  ω(k) = [Δxᵀ(k), rᵀ(k), 1]ᵀ                                     (7.3.1)
    omega = np.concatenate((dx, r, np.ones(1)))
    du = np.dot(Theta.T, omega)
    updated = adapt and np.sqrt(np.dot(epsilon, epsilon) / m2) > dead_zone
    if updated:
        _update(Theta, Psi, theta_lower, epsilon, ebar, zeta, xi, m2, Ds, Gamma, gamma_theta, row_weights, sigma0,
                sigma_m0, Theta0, Psi0, theta_lower0, held_rows, projection_radius)
    # the filters to k + 1: ζ(k+1) = −c ζ + ω behind ρ − 1 samples of delay; Δym(k+1) = −a Δym(k) + r(k − ρ + 1)
    newest_zeta = -c * zeta_line[-1] + omega
    newest_phi = -c * phi_line[-1] + du
    for i in range(zeta_line.shape[0] - 1):
        zeta_line[i] = zeta_line[i + 1]
        phi_line[i] = phi_line[i + 1]
    zeta_line[-1] = newest_zeta
    phi_line[-1] = newest_phi
    r_delayed = r
    if r_line.shape[0] > 0:
        r_delayed = r_line[0].copy()
        for i in range(r_line.shape[0] - 1):
            r_line[i] = r_line[i + 1]
        r_line[-1] = r
    ym_now = ym.copy()
    ym[:] = -a * ym + r_delayed
    e_prev[:] = e
    ebar_prev[:] = ebar
    return du, e, ym_now, epsilon, m2, updated
