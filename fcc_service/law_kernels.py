"""The continuous-time laws' sample, compiled (numba, cached on disk): for each law its error
signals, adaptive laws and filters, integrated over one sample by classical RK4 with the inputs
held (the zero-order hold of a digital FCC). The laws' classes keep the design and the bookkeeping;
the equations are here, once. One module, so that numba's cache (kept per file) never holds one
law's code compiled against another file's older helper.

Each law's state is one flat vector x, z first: z the filter bank's state
(`filter_bank.FilterBank`: ż = F z + G v, y = H z + J v). `groups` holds the [start, stop) of the
bank's groups named in the law's *_GROUPS (−1 for a group the law does not have).

- `ct_*`: chapters 3-5 and 9 (`ct_mrac.ContinuousMRAC`), x = [z, Θ (row-major, p × M), Ψ (M × M),
  θ-lower (M × M), τ], τ the time into the sample.
- `sensor_*`: chapter 6 (`sensor_mrac.SensorCompensatingMRAC`), x = [z, Θ (q × M), Ψ (M × M),
  θy1, …, θyM], θyi at [y_starts[i], y_starts[i+1]) after Ψ.
- `piecewise_*`: chapter 10 (`piecewise_mrac.PiecewiseMRAC`), x = [z, Θ(i) (modes × p × M), Ψ(i)
  (modes × M × M), θ(i)-lower (modes × M × M), ms, τ]; mode_groups[i] the rows of mode i's ζi, h[Δu]
  and ē(i) filters.
- `inverse_*`: chapter 8 (`inverse_mrac.InverseCompensatingMRAC`), x = [z, φ1, …, φM, d (M),
  θ-lower (M × M), τ], φi at [phi_starts[i], phi_starts[i+1]) after z; h[φiᵀχi]'s filters (zeta{i})
  sit at the same offsets in the bank's outputs (they come first, one per entry of φi)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def _filters(x, v, F, G, omega2_start, nu, M, slope):
    """d/dt x with only its filter part (and τ̇ = 1) filled in: ż = F z + G v, v the held inputs
    with the error filters' set by the caller (v is changed: pass a copy). When the law has
    F(s)[Δy] (omega2_start >= 0), its inputs are fed Δy extrapolated through the sample, Δy + slope·τ."""
    nz = F.shape[0]
    if omega2_start >= 0:
        tau = x[-1]
        for k in range(nu - 1):
            start = omega2_start + k * M
            v[start:start + M] += slope * tau
    out = np.zeros_like(x)
    out[:nz] = F @ x[:nz] + G @ v
    out[-1] = 1.0
    return out


# --- chapters 3-5 and 9 ---------------------------------------------------------------------------

CT_GROUPS = ("ym", "ebar", "zeta", "hu", "omega2")
_CT_YM, _CT_EBAR, _CT_ZETA, _CT_HU, _CT_OMEGA2 = range(len(CT_GROUPS))


def ct_pack(z, Theta, Psi, theta_lower, tau: float = 0.0) -> np.ndarray:
    return np.concatenate([z, Theta.ravel(), Psi.ravel(), theta_lower.ravel(), [tau]])


def ct_unpack(x: np.ndarray, nz: int, p: int, M: int) -> tuple:
    """(z, Θ, Ψ, θ-lower) as new arrays."""
    a, b = nz + p * M, nz + p * M + M * M
    return x[:nz].copy(), x[nz:a].reshape(p, M).copy(), x[a:b].reshape(M, M).copy(), x[b:b + M * M].reshape(M, M).copy()


@njit(cache=True, error_model="numpy")
def ct_signals(x, cdx, H, J, groups, p, M):
    """ε, m², ζ, ξ, ē, e, Δym at the law's state x with C Δx = cdx held:
    e = Δy − Δym, ē = ξm h[e] (3.3.8); ζ = h[ω], ξ = Θᵀζ − h[Δu] (3.3.12);
    ε = [0, θ2ᵀη2, …]ᵀ + Ψ ξ + ē (3.3.11); m² = 1 + ζᵀζ + ξᵀξ + Σ ηiᵀηi (4.3.22)."""
    nz = H.shape[1]
    Theta = x[nz:nz + p * M].reshape((p, M))
    Psi = x[nz + p * M:nz + p * M + M * M].reshape((M, M))
    lower = x[nz + p * M + M * M:nz + p * M + 2 * M * M].reshape((M, M))
    y = H @ x[:nz]
    ym = y[groups[_CT_YM, 0]:groups[_CT_YM, 1]].copy()
    e = cdx - ym
    ebar = y[groups[_CT_EBAR, 0]:groups[_CT_EBAR, 1]] + J[groups[_CT_EBAR, 0]:groups[_CT_EBAR, 1]] * e
    zeta = y[groups[_CT_ZETA, 0]:groups[_CT_ZETA, 1]].copy()
    xi = Theta.T @ zeta - y[groups[_CT_HU, 0]:groups[_CT_HU, 1]]
    epsilon = Psi @ xi + ebar
    m2 = 1.0 + zeta @ zeta + xi @ xi
    for i in range(1, M):
        for j in range(i):
            epsilon[i] += lower[i, j] * ebar[j]
            m2 += ebar[j] * ebar[j]
    return epsilon, m2, zeta, xi, ebar, e, ym


@njit(cache=True, error_model="numpy")
def _ct_rhs(x, cdx, v_in, slope, F, G, H, J, groups, p, M, nu, Ds, Gamma, Gamma_theta, adapt):
    """d/dt x with the inputs v_in = [ω; Δu; ·; r] held (e recomputed from z); with output feedback
    (omega2 present) F(s)[Δy] is fed Δy + slope·τ."""
    nz = H.shape[1]
    epsilon, m2, zeta, xi, ebar, e, _ = ct_signals(x, cdx, H, J, groups, p, M)
    v = v_in.copy()
    v[groups[_CT_EBAR, 0]:groups[_CT_EBAR, 1]] = e
    out = _filters(x, v, F, G, groups[_CT_OMEGA2, 0], nu, M, slope)
    if not adapt:
        return out
    eps_ds = epsilon @ Ds
    gamma_eps = Gamma @ epsilon
    base = nz
    for a in range(p):                                  # (3.3.15): Θ̇ = −ζ εᵀ Ds / m²
        for b in range(M):
            out[base + a * M + b] = -zeta[a] * eps_ds[b] / m2
    base += p * M
    for a in range(M):                                  # (3.3.16): Ψ̇ = −Γ ε ξᵀ / m²
        for b in range(M):
            out[base + a * M + b] = -gamma_eps[a] * xi[b] / m2
    base += M * M
    for i in range(1, M):                               # (3.3.14): θ̇i = −Γθ εi ηi / m²
        for j in range(i):
            out[base + i * M + j] = -Gamma_theta * epsilon[i] * ebar[j] / m2
    return out


@njit(cache=True, error_model="numpy")
def ct_rk4(x, duration_s, steps, cdx, v_in, slope, F, G, H, J, groups, p, M, nu, Ds, Gamma, Gamma_theta, adapt):
    """Classical RK4 over the sample, `steps` steps, inputs held (the zero-order hold)."""
    h = duration_s / steps
    for _ in range(steps):
        k1 = _ct_rhs(x, cdx, v_in, slope, F, G, H, J, groups, p, M, nu, Ds, Gamma, Gamma_theta, adapt)
        k2 = _ct_rhs(x + 0.5 * h * k1, cdx, v_in, slope, F, G, H, J, groups, p, M, nu, Ds, Gamma, Gamma_theta, adapt)
        k3 = _ct_rhs(x + 0.5 * h * k2, cdx, v_in, slope, F, G, H, J, groups, p, M, nu, Ds, Gamma, Gamma_theta, adapt)
        k4 = _ct_rhs(x + h * k3, cdx, v_in, slope, F, G, H, J, groups, p, M, nu, Ds, Gamma, Gamma_theta, adapt)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


# --- chapter 6 ------------------------------------------------------------------------------------

SENSOR_GROUPS = ("ym", "etilde", "zeta", "hu", "zeta_y", "h_yhat")
_S_YM, _S_ETILDE, _S_ZETA, _S_HU, _S_ZETA_Y, _S_H_YHAT = range(len(SENSOR_GROUPS))


def sensor_pack(z, Theta, Psi, theta_y) -> np.ndarray:
    return np.concatenate([z, Theta.ravel(), Psi.ravel(), *theta_y])


def sensor_unpack(x: np.ndarray, nz: int, q: int, M: int, y_starts: np.ndarray) -> tuple:
    """(z, Θ, Ψ, [θy1, …]) as new arrays."""
    a, b = nz + q * M, nz + q * M + M * M
    theta_y = [x[b + y_starts[i]:b + y_starts[i + 1]].copy() for i in range(M)]
    return x[:nz].copy(), x[nz:a].reshape(q, M).copy(), x[a:b].reshape(M, M).copy(), theta_y


@njit(cache=True, error_model="numpy")
def sensor_signals(x, psi_y, H, J, groups, q, M, y_starts):
    """ε̃, m², ζ, ξ, ζy (the outputs' blocks end to end), ê, ŷ, ym at the law's state x, the
    outputs' regressor blocks ψy = psi_y held: ŷi = θyiᵀψyi (6.2.12), ê = ŷ − ym (6.2.14),
    ẽ = ξm h[ê] (6.2.16), ξ = Θᵀζ − h[u] (6.2.18), ξyi = θyiᵀζyi − ξm h[ŷi] (6.2.20)-(6.2.21),
    ε̃ = ẽ + Ψ ξ + ξy (6.2.17), m² = 1 + ξᵀξ + ζᵀζ + Σ ζyiᵀζyi (6.2.26)."""
    nz = H.shape[1]
    Theta = x[nz:nz + q * M].reshape((q, M))
    Psi = x[nz + q * M:nz + q * M + M * M].reshape((M, M))
    base = nz + q * M + M * M
    y = H @ x[:nz]
    ym = y[groups[_S_YM, 0]:groups[_S_YM, 1]].copy()
    yhat = np.zeros(M)
    for i in range(M):
        for j in range(y_starts[i], y_starts[i + 1]):
            yhat[i] += x[base + j] * psi_y[j]
    ehat = yhat - ym
    etilde = y[groups[_S_ETILDE, 0]:groups[_S_ETILDE, 1]] + J[groups[_S_ETILDE, 0]:groups[_S_ETILDE, 1]] * ehat
    zeta = y[groups[_S_ZETA, 0]:groups[_S_ZETA, 1]].copy()
    xi = Theta.T @ zeta - y[groups[_S_HU, 0]:groups[_S_HU, 1]]
    zeta_y = y[groups[_S_ZETA_Y, 0]:groups[_S_ZETA_Y, 1]] + J[groups[_S_ZETA_Y, 0]:groups[_S_ZETA_Y, 1]] * psi_y
    xi_y = -(y[groups[_S_H_YHAT, 0]:groups[_S_H_YHAT, 1]] + J[groups[_S_H_YHAT, 0]:groups[_S_H_YHAT, 1]] * yhat)
    for i in range(M):
        for j in range(y_starts[i], y_starts[i + 1]):
            xi_y[i] += x[base + j] * zeta_y[j]
    epsilon = etilde + Psi @ xi + xi_y
    m2 = 1.0 + xi @ xi + zeta @ zeta + zeta_y @ zeta_y
    return epsilon, m2, zeta, xi, zeta_y, ehat, yhat, ym


@njit(cache=True, error_model="numpy")
def _sensor_rhs(x, v_in, psi_y, F, G, H, J, groups, q, M, y_starts, Gamma, Sp, Gamma_y, theta_ky_lower, adapt):
    nz = H.shape[1]
    epsilon, m2, zeta, xi, zeta_y, ehat, yhat, _ = sensor_signals(x, psi_y, H, J, groups, q, M, y_starts)
    v = v_in.copy()
    v[groups[_S_ETILDE, 0]:groups[_S_ETILDE, 1]] = ehat
    v[groups[_S_H_YHAT, 0]:groups[_S_H_YHAT, 1]] = yhat
    out = np.zeros_like(x)
    out[:nz] = F @ x[:nz] + G @ v
    if not adapt:
        return out
    sp_eps = Sp @ epsilon
    for a in range(q):                                  # (6.2.24): Θ̇ = −ζ ε̃ᵀ Spᵀ / m²
        for b in range(M):
            out[nz + a * M + b] = -zeta[a] * sp_eps[b] / m2
    gamma_eps = Gamma @ epsilon
    base = nz + q * M
    for a in range(M):                                  # (6.2.23): Ψ̇ = −Γ ε̃ ξᵀ / m²
        for b in range(M):
            out[base + a * M + b] = -gamma_eps[a] * xi[b] / m2
    base += M * M
    for i in range(M):                                  # (6.2.25), θkyi projected at its lower bound
        for j in range(y_starts[i], y_starts[i + 1]):
            out[base + j] = -Gamma_y * epsilon[i] * zeta_y[j] / m2
        first = base + y_starts[i]
        if x[first] <= theta_ky_lower and out[first] < 0:
            out[first] = 0.0
    return out


@njit(cache=True, error_model="numpy")
def sensor_rk4(x, duration_s, steps, v_in, psi_y, F, G, H, J, groups, q, M, y_starts, Gamma, Sp, Gamma_y,
               theta_ky_lower, adapt):
    """Classical RK4 over the sample, `steps` steps, inputs held (the zero-order hold)."""
    h = duration_s / steps
    for _ in range(steps):
        k1 = _sensor_rhs(x, v_in, psi_y, F, G, H, J, groups, q, M, y_starts, Gamma, Sp, Gamma_y, theta_ky_lower, adapt)
        k2 = _sensor_rhs(x + 0.5 * h * k1, v_in, psi_y, F, G, H, J, groups, q, M, y_starts, Gamma, Sp, Gamma_y,
                         theta_ky_lower, adapt)
        k3 = _sensor_rhs(x + 0.5 * h * k2, v_in, psi_y, F, G, H, J, groups, q, M, y_starts, Gamma, Sp, Gamma_y,
                         theta_ky_lower, adapt)
        k4 = _sensor_rhs(x + h * k3, v_in, psi_y, F, G, H, J, groups, q, M, y_starts, Gamma, Sp, Gamma_y,
                         theta_ky_lower, adapt)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


# --- chapter 8 ------------------------------------------------------------------------------------

INVERSE_GROUPS = ("ym", "ebar", "h_phichi", "omega2")
_I_YM, _I_EBAR, _I_H_PHICHI, _I_OMEGA2 = range(len(INVERSE_GROUPS))


def inverse_pack(z, phi, d, theta_lower) -> np.ndarray:
    return np.concatenate([z, *phi, d, theta_lower.ravel(), [0.0]])


def inverse_unpack(x: np.ndarray, nz: int, M: int, phi_starts: np.ndarray) -> tuple:
    """(z, [φ1, …], d, θ-lower) as new arrays."""
    b = nz + phi_starts[M]
    phi = [x[nz + phi_starts[i]:nz + phi_starts[i + 1]].copy() for i in range(M)]
    return x[:nz].copy(), phi, x[b:b + M].copy(), x[b + M:b + M + M * M].reshape(M, M).copy()


@njit(cache=True, error_model="numpy")
def inverse_signals(x, e, H, J, groups, M, phi_starts):
    """ε, m², ζ (the ζi end to end), ξ, ē at the law's state x and tracking error e:
    ē = ξm h[e], ξi = φiᵀζi − h[φiᵀχi], ε = ē + Θ0 ē + d ⊙ ξ (8.2.21), Θ0 strictly lower,
    m² = 1 + Σ ζiᵀζi + ξᵀξ + Σ ηiᵀηi."""
    nz = H.shape[1]
    phi = x[nz:nz + phi_starts[M]]
    b = nz + phi_starts[M]
    d = x[b:b + M]
    lower = x[b + M:b + M + M * M].reshape((M, M))
    y = H @ x[:nz]
    ebar = y[groups[_I_EBAR, 0]:groups[_I_EBAR, 1]] + J[groups[_I_EBAR, 0]:groups[_I_EBAR, 1]] * e
    zeta = y[:phi_starts[M]].copy()
    xi = -y[groups[_I_H_PHICHI, 0]:groups[_I_H_PHICHI, 1]]
    for i in range(M):
        for j in range(phi_starts[i], phi_starts[i + 1]):
            xi[i] += phi[j] * zeta[j]
    epsilon = ebar + d * xi
    m2 = 1.0 + zeta @ zeta + xi @ xi
    for i in range(1, M):
        for j in range(i):
            epsilon[i] += lower[i, j] * ebar[j]
            m2 += ebar[j] * ebar[j]
    return epsilon, m2, zeta, xi, ebar


@njit(cache=True, error_model="numpy")
def _inverse_rhs(x, dy, v_in, slope, F, G, H, J, groups, M, nu, phi_starts, n_i, sign_d, bound_lower, bound_upper,
         gamma_phi, gamma_theta, gamma_d, adapt):
    """d/dt x, the inputs v_in held, Δy extrapolated through the sample as Δy + slope·τ."""
    nz = H.shape[1]
    tau = x[-1]
    e = dy + slope * tau - (H[groups[_I_YM, 0]:groups[_I_YM, 1]] @ x[:nz])
    v = v_in.copy()
    v[groups[_I_EBAR, 0]:groups[_I_EBAR, 1]] = e
    out = _filters(x, v, F, G, groups[_I_OMEGA2, 0], nu, M, slope)
    if not adapt:
        return out
    epsilon, m2, zeta, xi, ebar = inverse_signals(x, e, H, J, groups, M, phi_starts)
    for i in range(M):                                      # (8.2.24), θ_Ni projected
        for j in range(phi_starts[i], phi_starts[i + 1]):
            step = -sign_d[i] * gamma_phi * epsilon[i] * zeta[j] / m2
            k = j - phi_starts[i]
            if k < n_i:
                value = x[nz + j]
                if (value <= bound_lower[k] and step < 0) or (value >= bound_upper[k] and step > 0):
                    step = 0.0
            out[nz + j] = step
    b = nz + phi_starts[M]
    for i in range(M):                                      # (8.2.25)
        out[b + i] = -gamma_d * epsilon[i] * xi[i] / m2
    for i in range(1, M):                                   # (8.2.23)
        for j in range(i):
            out[b + M + i * M + j] = -gamma_theta * epsilon[i] * ebar[j] / m2
    return out


@njit(cache=True, error_model="numpy")
def inverse_rk4(x, duration_s, steps, dy, v_in, slope, F, G, H, J, groups, M, nu, phi_starts, n_i, sign_d, bound_lower,
        bound_upper, gamma_phi, gamma_theta, gamma_d, adapt):
    """Classical RK4 over the sample, `steps` steps, inputs held (the zero-order hold)."""
    h = duration_s / steps
    for _ in range(steps):
        k1 = _inverse_rhs(x, dy, v_in, slope, F, G, H, J, groups, M, nu, phi_starts, n_i, sign_d,
                          bound_lower, bound_upper, gamma_phi, gamma_theta, gamma_d, adapt)
        k2 = _inverse_rhs(x + 0.5 * h * k1, dy, v_in, slope, F, G, H, J, groups, M, nu, phi_starts, n_i, sign_d,
                          bound_lower, bound_upper, gamma_phi, gamma_theta, gamma_d, adapt)
        k3 = _inverse_rhs(x + 0.5 * h * k2, dy, v_in, slope, F, G, H, J, groups, M, nu, phi_starts, n_i, sign_d,
                          bound_lower, bound_upper, gamma_phi, gamma_theta, gamma_d, adapt)
        k4 = _inverse_rhs(x + h * k3, dy, v_in, slope, F, G, H, J, groups, M, nu, phi_starts, n_i, sign_d,
                          bound_lower, bound_upper, gamma_phi, gamma_theta, gamma_d, adapt)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


# --- chapter 10 -----------------------------------------------------------------------------------

PIECEWISE_GROUPS = ("ym", "omega2")
_P_YM, _P_OMEGA2 = range(len(PIECEWISE_GROUPS))
_P_ZETA, _P_HU, _P_EBAR = range(3)


def piecewise_pack(z, Theta, Psi, theta_lower, ms: float) -> np.ndarray:
    return np.concatenate([z, np.ravel(Theta), np.ravel(Psi), np.ravel(theta_lower), [ms, 0.0]])


def piecewise_unpack(x: np.ndarray, nz: int, modes: int, p: int, M: int) -> tuple:
    """(z, [Θ(i)], [Ψ(i)], [θ(i)-lower], ms) as new arrays."""
    a, b = nz + modes * p * M, nz + modes * (p * M + M * M)
    Theta = list(x[nz:a].reshape(modes, p, M).copy())
    Psi = list(x[a:b].reshape(modes, M, M).copy())
    lower = list(x[b:b + modes * M * M].reshape(modes, M, M).copy())
    return x[:nz].copy(), Theta, Psi, lower, float(x[-2])


@njit(cache=True, error_model="numpy")
def piecewise_signals(x, e, chi, H, J, mode_groups, p, M):
    """ε, m², and per mode ζi, ξi, ē(i) (rows of three arrays) at the law's state x and error e:
    ē(i) = ξm h[χi e] (10.3.5), ζi = h[χi ω], ξi = Θ(i)ᵀζi − h[χi Θ(i)ᵀω] (10.3.7)-(10.3.9),
    ε = Σi ([0, θ(i)2ᵀη(i)2, …]ᵀ + ē(i) + Ψ(i) ξi) (10.3.10), m² = 1 + ms (10.3.17)."""
    nz = H.shape[1]
    modes = mode_groups.shape[0]
    Theta = x[nz:nz + modes * p * M].reshape((modes, p, M))
    b = nz + modes * p * M
    Psi = x[b:b + modes * M * M].reshape((modes, M, M))
    b += modes * M * M
    lower = x[b:b + modes * M * M].reshape((modes, M, M))
    y = H @ x[:nz]
    epsilon = np.zeros(M)
    zeta, xi, ebar = np.zeros((modes, p)), np.zeros((modes, M)), np.zeros((modes, M))
    for i in range(modes):
        rows = mode_groups[i]
        ebar[i] = y[rows[_P_EBAR, 0]:rows[_P_EBAR, 1]] + J[rows[_P_EBAR, 0]:rows[_P_EBAR, 1]] * (chi[i] * e)
        zeta[i] = y[rows[_P_ZETA, 0]:rows[_P_ZETA, 1]]
        xi[i] = Theta[i].T @ zeta[i] - y[rows[_P_HU, 0]:rows[_P_HU, 1]]
        epsilon += ebar[i] + Psi[i] @ xi[i]
        for j in range(1, M):
            for k in range(j):
                epsilon[j] += lower[i, j, k] * ebar[i, k]
    return epsilon, 1.0 + x[-2], zeta, xi, ebar


@njit(cache=True, error_model="numpy")
def _piecewise_rhs(x, cdx, v_in, chi, du, dy, slope, F, G, H, J, groups, mode_groups, p, M, nu, Ds, Theta0,
                   sigma_m, sigma0, delta0, Gamma, Gamma_theta, adapt):
    """d/dt x, inputs and χ held: the filters (ē(i)'s fed χi e), ṁs (10.3.17) and, adapting,
    (10.3.14)-(10.3.16) per mode with switching-σ on Θ(i)."""
    nz = H.shape[1]
    modes = mode_groups.shape[0]
    e = cdx - H[groups[_P_YM, 0]:groups[_P_YM, 1]] @ x[:nz]
    epsilon, m2, zeta, xi, ebar = piecewise_signals(x, e, chi, H, J, mode_groups, p, M)
    v = v_in.copy()
    for i in range(modes):
        v[mode_groups[i, _P_EBAR, 0]:mode_groups[i, _P_EBAR, 1]] = chi[i] * e
    out = _filters(x, v, F, G, groups[_P_OMEGA2, 0], nu, M, slope)
    out[-2] = -2.0 * delta0 * x[-2] + du @ du + dy @ dy
    if not adapt:
        return out
    gamma_eps = Gamma @ epsilon
    for i in range(modes):
        base = nz + i * p * M
        offset = x[base:base + p * M] - Theta0[i].ravel()
        ratio = np.sqrt(offset @ offset) / sigma_m[i]
        sigma = sigma0 * min(max(ratio - 1.0, 0.0), 1.0)
        eps_ds = epsilon @ Ds[i]
        for a in range(p):                              # (10.3.15): Θ̇(i) = −ζi εᵀ Dsi / m² + Fi
            for c in range(M):
                out[base + a * M + c] = -zeta[i, a] * eps_ds[c] / m2 - sigma * offset[a * M + c]
        base = nz + modes * p * M + i * M * M
        for a in range(M):                              # (10.3.16): Ψ̇(i) = −Γ ε ξiᵀ / m²
            for c in range(M):
                out[base + a * M + c] = -gamma_eps[a] * xi[i, c] / m2
        base = nz + modes * (p * M + M * M) + i * M * M
        for j in range(1, M):                           # (10.3.14): θ̇(i)j = −Γθ η(i)j εj / m²
            for k in range(j):
                out[base + j * M + k] = -Gamma_theta * epsilon[j] * ebar[i, k] / m2
    return out


@njit(cache=True, error_model="numpy")
def piecewise_rk4(x, duration_s, steps, cdx, v_in, chi, du, dy, slope, F, G, H, J, groups, mode_groups, p, M, nu,
                  Ds, Theta0, sigma_m, sigma0, delta0, Gamma, Gamma_theta, adapt):
    """Classical RK4 over the sample, `steps` steps, inputs and χ held (the zero-order hold)."""
    h = duration_s / steps
    for _ in range(steps):
        k1 = _piecewise_rhs(x, cdx, v_in, chi, du, dy, slope, F, G, H, J, groups, mode_groups, p, M, nu, Ds, Theta0,
                            sigma_m, sigma0, delta0, Gamma, Gamma_theta, adapt)
        k2 = _piecewise_rhs(x + 0.5 * h * k1, cdx, v_in, chi, du, dy, slope, F, G, H, J, groups, mode_groups, p, M,
                            nu, Ds, Theta0, sigma_m, sigma0, delta0, Gamma, Gamma_theta, adapt)
        k3 = _piecewise_rhs(x + 0.5 * h * k2, cdx, v_in, chi, du, dy, slope, F, G, H, J, groups, mode_groups, p, M,
                            nu, Ds, Theta0, sigma_m, sigma0, delta0, Gamma, Gamma_theta, adapt)
        k4 = _piecewise_rhs(x + h * k3, cdx, v_in, chi, du, dy, slope, F, G, H, J, groups, mode_groups, p, M, nu, Ds,
                            Theta0, sigma_m, sigma0, delta0, Gamma, Gamma_theta, adapt)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x
