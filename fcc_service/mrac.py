"""Discrete-time multivariable state-feedback MRAC, dissertation §7.3 (pure core, no I/O).

Plant (7.1.5): Δx(k+1) = A Δx(k) + B Δu(k) + f0, Δy = C Δx; A, B, f0 unknown and piecewise
constant (damage). Reference model (7.1.6): Δym = Wm(z)[r], Wm(z) = ξm(z)⁻¹ = diag{1/(z + ai)}.
Filter h(z) = 1/(z + c), of the degree of ξm(z) (deg 1), |c| < 1.

Per sample k, in this order (ALGORITHMS.md S4.6; causal: everything uses data up to k):
    e(k)  = C Δx(k) − Δym(k)
    ē(k)  = ξm(z) h(z)[e](k)                                   (7.3.16)
    ηi(k) = [ē1(k), …, ē_{i−1}(k)]ᵀ                             (7.3.17)
    ξ(k)  = Θᵀ(k) ζ(k) − h(z)[Θᵀω](k),   ζ(k) = h(z)[ω](k)      (7.3.20)
    ε(k)  = [0, θ2ᵀη2, …, θMᵀηM]ᵀ + Ψ(k) ξ(k) + ē(k)           (7.3.19)
    Δu(k) = Θᵀ(k) ω(k),  ω(k) = [Δxᵀ(k), rᵀ(k), 1]ᵀ            (7.3.1)
    θi(k+1)  = θi(k) − Γθi εi(k) ηi(k) / m²(k)                 (7.3.22)
    Θᵀ(k+1)  = Θᵀ(k) − Ds ε(k) ζᵀ(k) / m²(k)                   (7.3.23)
    Ψ(k+1)   = Ψ(k) − Γ ε(k) ξᵀ(k) / m²(k)                     (7.3.24)
    m²(k) = 1 + ζᵀζ + ξᵀξ + Σ ηiᵀηi
The adaptive law sees the *commanded* Δu (pitfall 2 of ALGORITHMS.md §0.1): any saturation is
applied outside, by the node, and counted there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fcc_service import conditions, design


@dataclass
class MracConfig:
    """Tunables. γi > 0 are the magnitudes of Ds; their signs come from the design info (7.3.12).

    Defaults follow ALGORITHMS.md S4.8: γi = gamma_fraction / |Kp,ii| so that Ds S Ds ≈ fraction·I,
    Γ = I, Γθi = I, and Θ(0), Ψ(0), θi(0) = init_fraction × the nominal matching values.
    """

    a: tuple[float, ...] = (0.0, 0.0)          # ξm(z) = diag{z + ai}; ai = 0 gives Wm = 1/z (7.4.7).
                                               # Wm's DC gain is 1/(1 + ai): with ai ≠ 0, scale r by
                                               # (1 + ai) for ym to settle at r's level
    c: float = 0.0                             # h(z) = 1/(z + c)
    gamma: tuple[float, ...] | None = None     # None: gamma_fraction / |Kp,ii| of the nominal model
    gamma_fraction: float = 0.8
    Gamma: tuple[tuple[float, ...], ...] | None = None        # None: I
    Gamma_theta: float = 1.0                   # Γθi = Gamma_theta · I_{i−1}
    init_fraction: float = 0.8
    adapt: bool = True                         # False: the fixed-gain baseline, Δu = Θ(0)ᵀω for ever
                                               # (with init_fraction = 1, the nominal matching
                                               # controller (7.3.2), (7.3.7)–(7.3.8))


@dataclass
class MracStep:
    """What one sample produced (for the node's status message and for tests)."""

    du: np.ndarray
    e: np.ndarray
    ym: np.ndarray
    epsilon: np.ndarray
    m2: float


class DiscreteMRAC:
    def __init__(self, A, B, C, minor_signs: list[int], config: MracConfig | None = None):
        cfg = config or MracConfig()
        A, B, C = (np.asarray(m, dtype=float) for m in (A, B, C))
        self.n, self.M = A.shape[0], C.shape[0]
        if B.shape[1] != self.M:
            raise design.DesignError(f"square design needed: {B.shape[1]} inputs for {self.M} outputs")
        self.C = C
        self.a = np.asarray(cfg.a, dtype=float)
        self.c = float(cfg.c)
        if self.a.shape != (self.M,) or np.any(np.abs(self.a) >= 1):
            raise design.DesignError(f"ξm(z) = diag{{z + ai}} needs {self.M} values with |ai| < 1, got {cfg.a}")
        if not abs(self.c) < 1:
            raise design.DesignError(f"h(z) = 1/(z + c) needs |c| < 1, got {self.c}")

        conditions.require(A, B, C)                 # (A1)-(A4) on the model it is given, or refuse
        kp_nominal = design.high_frequency_gain(A, B, C)
        nominal_signs = design.leading_minor_signs(kp_nominal)
        if nominal_signs != list(minor_signs):
            raise design.DesignError(f"(A4): design info says the leading minors of Kp have signs {minor_signs}, "
                                     f"but the nominal model's Kp = CB has {nominal_signs}")
        gamma = (np.asarray(cfg.gamma, dtype=float) if cfg.gamma is not None
                 else cfg.gamma_fraction / np.abs(np.diag(kp_nominal)))
        if gamma.shape != (self.M,) or np.any(gamma <= 0):
            raise design.DesignError(f"γi must be {self.M} positive numbers, got {gamma.tolist()}")
        self.Ds = np.diag(np.array(design.ds_signs(list(minor_signs))) * gamma)
        design.check_sign_assumption(self.Ds, list(minor_signs))
        self.Gamma = np.eye(self.M) if cfg.Gamma is None else np.asarray(cfg.Gamma, dtype=float)
        self.Gamma_theta = [cfg.Gamma_theta * np.eye(i - 1) for i in range(2, self.M + 1)]
        nominal = design.matching_gains(A, B, C, self.a, self.Ds)
        _, S_nominal = design.lds(kp_nominal, self.Ds)
        design.check_gain_bounds(self.Gamma, self.Gamma_theta, self.Ds, S_nominal)
        self.nominal = nominal
        self.adapt = bool(cfg.adapt)

        f = cfg.init_fraction
        self.Theta = f * nominal.theta                      # (n+M+1) × M
        self.Psi = f * nominal.psi                          # M × M
        self.theta_lower = f * nominal.theta_lower          # row i holds θiᵀ in columns < i
        dim_omega = self.n + self.M + 1
        self.zeta = np.zeros(dim_omega)                     # ζ(k) = h(z)[ω](k)
        self.phi = np.zeros(self.M)                         # h(z)[Θᵀω](k)
        self.ym = np.zeros(self.M)                          # Δym(k)
        self.e_prev = np.zeros(self.M)
        self.ebar_prev = np.zeros(self.M)
        self.k = 0

    def step(self, dx: np.ndarray, r: np.ndarray) -> MracStep:
        """One sample: Δx(k), r(k) in; Δu(k) out; parameters advanced to k+1."""
        dx = np.asarray(dx, dtype=float)
        r = np.asarray(r, dtype=float)
        # e(k) = C Δx(k) − Δym(k)
        e = self.C @ dx - self.ym
        # ē(k) = −c ē(k−1) + e(k) + ai e(k−1)   [ē = (z + ai)/(z + c)[e]]         (7.3.16)
        ebar = -self.c * self.ebar_prev + e + self.a * self.e_prev
        # ξ(k) = Θᵀ(k) ζ(k) − h(z)[Θᵀω](k)                                          (7.3.20)
        xi = self.Theta.T @ self.zeta - self.phi
        # ε(k) = [0, θ2ᵀη2, …]ᵀ + Ψ ξ + ē,  ηi = ē[:i−1]                             (7.3.19)
        lower = np.tril(self.theta_lower, -1) @ ebar
        epsilon = lower + self.Psi @ xi + ebar
        # m²(k) = 1 + ζᵀζ + ξᵀξ + Σi ηiᵀηi
        m2 = 1.0 + self.zeta @ self.zeta + xi @ xi + sum(ebar[:i] @ ebar[:i] for i in range(1, self.M))
        # Δu(k) = Θᵀ(k) ω(k)                                                        (7.3.1)
        omega = np.concatenate([dx, r, [1.0]])
        du = self.Theta.T @ omega
        if not self.adapt:
            self._advance_filters(omega, du, r, e, ebar)
            return MracStep(du=du, e=e, ym=self.ym_prev, epsilon=epsilon, m2=m2)
        # θi(k+1) = θi(k) − Γθi εi ηi / m²                                           (7.3.22)
        for i in range(1, self.M):
            self.theta_lower[i, :i] -= self.Gamma_theta[i - 1] @ ebar[:i] * epsilon[i] / m2
        # Θᵀ(k+1) = Θᵀ(k) − Ds ε ζᵀ / m²                                            (7.3.23)
        self.Theta -= np.outer(self.zeta, self.Ds @ epsilon) / m2
        # Ψ(k+1) = Ψ(k) − Γ ε ξᵀ / m²                                                (7.3.24)
        self.Psi -= np.outer(self.Gamma @ epsilon, xi) / m2
        self._advance_filters(omega, du, r, e, ebar)
        return MracStep(du=du, e=e, ym=self.ym_prev, epsilon=epsilon, m2=m2)

    def _advance_filters(self, omega, du, r, e, ebar) -> None:
        """Filter states to k+1: ζ(k+1) = −c ζ + ω, h[Θᵀω](k+1) = −c h[Θᵀω] + Δu, Δym(k+1) = −a Δym + r."""
        self.zeta = -self.c * self.zeta + omega
        self.phi = -self.c * self.phi + du
        self.ym_prev = self.ym
        self.ym = -self.a * self.ym + r
        self.e_prev, self.ebar_prev = e, ebar
        self.k += 1

    def parameter_norms(self) -> dict:
        return {"theta_norm": float(np.linalg.norm(self.Theta)), "psi_norm": float(np.linalg.norm(self.Psi)),
                "theta2_norm": float(np.linalg.norm(np.tril(self.theta_lower, -1)))}
