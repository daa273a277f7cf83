"""Output-feedback regressor of the continuous-time MRAC, dissertation chapter 5 (pure).

Chapter 5 closes the loop on Δy only (5.3.1):

    Δv0 = Θ1ᵀ ω1 + Θ2ᵀ ω2 + Θ20 Δy + Θ3 r + Θ4,   ω1 = F(s)[Δv0],  ω2 = F(s)[Δy],
    F(s) = A0(s)/Λ(s),  A0(s) = [I_M, s I_M, …, s^{ν̄0−2} I_M]ᵀ,  deg Λ = ν̄0 − 1,

ν̄0 an upper bound of the observability index (A2 of §5.1). The nominal parameters solve the
matching equation (5.3.4) = (2.4.62)

    I − Θ1*ᵀ F(s) − (Θ2*ᵀ F(s) + Θ20*) G(s) = Θ3* ξm(s) G(s),   Θ3* = Kp⁻¹.

They are computed here from the state-feedback matching gains (K1*, K2* of (2.4.17)), which satisfy
I − K1*ᵀ (sI − A)⁻¹ B = K2* ξm(s) G(s): any Θ1*, Θ2*, Θ20* with

    K1*ᵀ (sI − A)⁻¹ B = Θ1*ᵀ F(s) + (Θ2*ᵀ F(s) + Θ20*) G(s)                           (*)

solve (5.3.4) with Θ3* = K2*. (*) is linear in the unknowns: it is imposed at many points s of the
imaginary axis and solved by least squares, and the solution is accepted only when (*) holds to
rounding at every point (the text gives no construction; this reading is the one that makes
Lemma 5.3.1 constructive for the GTM's models)."""

from __future__ import annotations

import numpy as np

from fcc_service import design, filter_bank

MATCH_TOL = 1e-8          # relative residual of (*) accepted as exact


def observability_index(A, C, tol: float = 1e-9) -> int:
    """The smallest ν with rank [C; C A; …; C A^{ν−1}] = n (A2 of §5.1)."""
    A, C = np.asarray(A, dtype=float), np.asarray(C, dtype=float)
    n = A.shape[0]
    rows = C.copy()
    for nu in range(1, n + 1):
        if np.linalg.matrix_rank(rows, tol=tol * max(1.0, np.abs(rows).max())) == n:
            return nu
        rows = np.vstack([rows, C @ np.linalg.matrix_power(A, nu)])
    raise design.DesignError("(A2): (A, C) is not observable")


def regressor_filters(M: int, nu: int, pole: float) -> list:
    """F(s) entry by entry, in ω1's order: s^k/Λ(s) for k = 0 … ν−2, each on channels 1 … M;
    Λ(s) = (s + pole)^{ν−1}."""
    lam = filter_bank.repeated_pole(pole, nu - 1)
    return [(np.eye(1, k + 1)[0], lam) for k in range(nu - 1) for _ in range(M)]


def matching(A, B, C, K1T, nu: int, pole: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Θ1*ᵀ, Θ2*ᵀ (M × M(ν−1)) and Θ20* (M × M) solving (*); DesignError when no exact solution."""
    A, B, C, K1T = (np.asarray(m, dtype=float) for m in (A, B, C, K1T))
    n, M = A.shape[0], C.shape[0]
    lam = filter_bank.repeated_pole(pole, nu - 1)
    columns, targets = [], []
    for w in np.logspace(-3, 3, 120):
        s = 1j * w
        resolvent_B = np.linalg.solve(s * np.eye(n) - A, B)
        G = C @ resolvent_B
        A0 = np.vstack([s ** k * np.eye(M) for k in range(nu - 1)]) / np.polyval(lam, s)
        columns.append(np.vstack([A0, A0 @ G, G]))              # P Φ(s) = K1*ᵀ (sI − A)⁻¹ B, P = [Θ1ᵀ Θ2ᵀ Θ20]
        targets.append(K1T @ resolvent_B)
    Phi, T = np.hstack(columns), np.hstack(targets)
    Phi_ri, T_ri = np.hstack([Phi.real, Phi.imag]), np.hstack([T.real, T.imag])
    P = np.linalg.lstsq(Phi_ri.T, T_ri.T, rcond=None)[0].T
    residual = max(np.abs(P @ phi - t).max() / max(np.abs(t).max(), 1e-300) for phi, t in zip(columns, targets))
    if residual > MATCH_TOL:
        raise design.DesignError(f"(A2): no output-feedback matching with ν̄0 = {nu} (relative residual "
                                 f"{residual:.2g}); ν̄0 must bound the observability index")
    k = M * (nu - 1)
    return P[:, :k], P[:, k:2 * k], P[:, 2 * k:]
