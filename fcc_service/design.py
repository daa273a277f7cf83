"""Design information of the discrete-time MRAC: Kp, relative degrees, LDS, matching gains, gain checks.

Everything here is computed from the *nominal* sampled model of the operating-point file; the
damaged plant is unknown to the FCC (dissertation §7.1, assumptions (A1)–(A4)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

# the aircraft's design information (A3)-(A4), where the FCC's design starts
from ftc_aircraft.conditions import DesignError, high_frequency_gain


def ds_signs(minor_signs: list[int]) -> list[int]:
    """Signs of Ds = diag{sign(Δ1)γ1, sign(Δ2/Δ1)γ2, …} (7.3.12)."""
    out, prev = [], 1
    for s in minor_signs:
        out.append(s * prev)
        prev = s
    return out


def ldu(K: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K = L D U, L unit lower, D diagonal, U unit upper (2.3.3)–(2.3.4), by Doolittle without pivoting."""
    m = K.shape[0]
    L, U = np.eye(m), np.array(K, dtype=float)
    for j in range(m):
        for i in range(j + 1, m):
            L[i, j] = U[i, j] / U[j, j]
            U[i, :] -= L[i, j] * U[j, :]
    d = np.diag(U).copy()
    return L, np.diag(d), U / d[:, None]


def lds(K: np.ndarray, Ds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """K = Ls Ds S (2.3.5)–(2.3.6): Ls = L Ds U^{−T} Ds⁻¹ unit lower, S = Uᵀ Ds⁻¹ D U = Sᵀ."""
    L, D, U = ldu(K)
    Ds_inv = np.linalg.inv(Ds)
    Ls = L @ Ds @ np.linalg.inv(U).T @ Ds_inv
    S = U.T @ Ds_inv @ D @ U
    return Ls, S


@dataclass(frozen=True)
class MatchingGains:
    """Nominal Θ* = [K1*ᵀ, K2*, K3*]ᵀ and the LDS parameters θi*, Ψ* = Ds S (7.3.2), (7.3.8), (7.3.15)."""

    theta: np.ndarray          # (n + M + 1) × M, Δu = Θᵀ ω, ω = [Δx; r; 1]
    psi: np.ndarray            # M × M, Ψ* = Ds S = Ls⁻¹ Kp
    theta_lower: np.ndarray    # M × M strictly lower, Θ0* = Ls⁻¹ − I
    kp: np.ndarray


def matching_gains(A, B, C, a, Ds, f0=None, degree: int = 1) -> MatchingGains:
    """Nominal gains for Wm(z) = diag{1/(z^{ρ−1}(z + ai))}.

    k0iᵀ = −ci A^ρ − ai ci A^{ρ−1} (ρ = 1: −ci A − ai ci), K1*ᵀ = Kp⁻¹ K0, K2* = Kp⁻¹ (7.3.2) with
    (2.4.15)–(2.4.17) in discrete time; K3* = −Kp⁻¹ ξm(1) d, d = C(I − A − B K1*ᵀ)⁻¹ f0
    (7.3.7)–(7.3.8) (K1* read as K1*ᵀ: docs/theory.md, T18).
    """
    A, B, C = (np.asarray(m, dtype=float) for m in (A, B, C))
    a = np.asarray(a, dtype=float)
    n, M = A.shape[0], C.shape[0]
    kp = high_frequency_gain(A, B, C, degree)
    kp_inv = np.linalg.inv(kp)
    CA = C @ np.linalg.matrix_power(A, degree - 1)
    K0 = -(CA @ A) - a[:, None] * CA
    K1T = kp_inv @ K0
    K2 = kp_inv
    f0 = np.zeros(n) if f0 is None else np.asarray(f0, dtype=float)
    d = C @ np.linalg.solve(np.eye(n) - A - B @ K1T, f0)
    K3 = -kp_inv @ (np.diag(1.0 + a) @ d)   # ξm(1) = diag{1 + ai}
    theta = np.vstack([K1T.T, K2.T, K3[None, :]])
    Ls, S = lds(kp, Ds)
    return MatchingGains(theta=theta, psi=Ds @ S, theta_lower=np.linalg.inv(Ls) - np.eye(M), kp=kp)


def with_input_delay(A, B, C, samples: int = 1):
    """The sampled model seen through a whole-sample command delay: state [Δx(k); Δu(k−1); …;
    Δu(k−d)], Δx(k+1) = A Δx(k) + B Δu(k−d). Each delay sample raises every relative degree by one
    (so ξm gains a factor z per sample) and leaves Kp = C A^{ρ−1} B = C B and the zeros unchanged;
    the delayed commands are states the FCC knows, so they enter its regressor ω."""
    A, B, C = (np.asarray(m, dtype=float) for m in (A, B, C))
    n, m = B.shape
    if samples == 0:
        return A, B, C
    N = n + samples * m
    Ad, Bd = np.zeros((N, N)), np.zeros((N, m))
    Ad[:n, :n] = A
    Ad[:n, N - m:] = B                      # the oldest delayed command acts on the plant
    for j in range(1, samples):             # Δu(k−j) → Δu(k−j−1) slot
        Ad[n + j * m:n + (j + 1) * m, n + (j - 1) * m:n + j * m] = np.eye(m)
    Bd[n:n + m] = np.eye(m)
    return Ad, Bd, np.hstack([C, np.zeros((C.shape[0], samples * m))])


def check_gain_bounds(Gamma: np.ndarray, Gamma_theta: list[np.ndarray], Ds: np.ndarray,
                      S: np.ndarray | None = None) -> None:
    """0 < Γ = Γᵀ < 2I, 0 < Γθi = Γθiᵀ < 2I, and 0 < Ds S Ds < 2I when S is known ((7.3.22)–(7.3.24))."""
    def in_band(name: str, G: np.ndarray) -> None:
        G = np.atleast_2d(np.asarray(G, dtype=float))
        if not np.allclose(G, G.T):
            raise DesignError(f"{name} must be symmetric, got {G.tolist()}")
        eig = np.linalg.eigvalsh(G)
        if not (eig.min() > 0 and eig.max() < 2):
            raise DesignError(f"{name} must satisfy 0 < {name} < 2I; its eigenvalues are {eig.tolist()}")

    in_band("Γ", Gamma)
    for i, G in enumerate(Gamma_theta, start=2):
        in_band(f"Γθ{i}", G)
    if S is not None:
        in_band("Ds S Ds", Ds @ S @ Ds)


def check_sign_assumption(Ds: np.ndarray, minor_signs: list[int]) -> None:
    """(A4): the signs of Ds must be those that the design info's leading-minor signs imply (7.3.12)."""
    expected = ds_signs(minor_signs)
    actual = [int(np.sign(v)) for v in np.diag(Ds)]
    if actual != expected:
        raise DesignError(f"(A4): Ds has signs {actual} but the design info's leading minors of Kp have signs "
                          f"{minor_signs}, which need Ds signs {expected} (7.3.12)")


def lower_norm(theta_lower: np.ndarray) -> float:
    """‖θ2, …, θM‖: the Frobenius norm of the strict lower triangle of θ-lower (the θi of (7.3.22)
    and its continuous-time twins), for the FCC's status; without building a masked copy."""
    rows, cols = _strict_lower(len(theta_lower))
    lower = theta_lower[rows, cols]
    return math.sqrt(float(lower @ lower))


@lru_cache(maxsize=None)
def _strict_lower(size: int) -> tuple[np.ndarray, np.ndarray]:
    return np.tril_indices(size, -1)
