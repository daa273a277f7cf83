"""Adaptive output-feedback compensation of an actuator nonlinearity, dissertation chapter 8: the
synthetic-jet actuator (SJA) with an adaptive inverse (pure core).

Plant (8.1.1)-(8.1.4): ẋ = A x + B u, y = C x, u = N(v) not measured; each channel is an SJA
(8.1.13): u_i = N_i(v_i) = θ*_i2 − θ*_i1 / v_i, v_i > 0 (the squared peak-to-peak voltage), θ*_i1 > 0
and θ*_i2 unknown. Objective y → ym = Wm(s)[r], Wm = ξm⁻¹ diagonal.

Adaptive inverse (8.1.14): v_i = θ_i1 / (θ_i2 − ud_i), i.e. ud_i = −θ_Niᵀ ω_Ni with θ_Ni = [θ_i1, θ_i2]ᵀ,
ω_Ni = [1/v_i, −1]ᵀ. The text writes ω_N = [−1/v, 1]ᵀ next to "−θᵀω" (sign-inconsistent, ALGORITHMS.md
A26); the "minus" convention is read throughout, so that (8.1.9)-(8.1.11) hold as printed.

Controller (8.2.12), with Kp = L D* U (LDU, D* = diag{d_i*}) and Φ* = U Θ* of chapter 5's matching
(8.2.1) = (5.3.4) (built from the state-feedback gains as in fcc_service.output_feedback):

    ud = [φ_θ1ᵀω_θ1, …, φ_θ,M−1ᵀω_θ,M−1, 0]ᵀ + Φ4ᵀω4 + Φ2ᵀω2 + Φ20 y + Φ3 r            (8.2.12)
    ω_θi = [ω_N,i+1ᵀ, …, ω_NMᵀ]ᵀ (8.2.9),  ω4 = Aθ(s)/Λ(s)[ω_N] (8.2.10),  ω2 = F(s)[y]

with nominal φ*_θi = [−φ*_ij θ*_Njᵀ]_{j>i}, Φ4*ᵀ = −[Φ11*ᵀΘ*_Nᵀ, …, Φ1,ν−1*ᵀΘ*_Nᵀ]. The SJA's a_N = 0, so
ω40 = F(s)[a_N] and the a_j entries of ω_θi vanish and are left out. Row i needs ω_Nj for j > i only:
ud_M, v_M, then ud_{M−1}, …, ud_1 (no algebraic loop). Where θ_i2 − ud_i < `margin` the inverse
saturates at v_i = θ_i1/margin (the text's opposite-panel sign split is not modelled: one SJA per
channel gives u_i < θ*_i2 only); the excess enters φ_iᵀχ_i below, as it must.

Error model and laws (8.2.14)-(8.2.25), φ_i = [θ_Niᵀ, φ_θiᵀ, row i of [Φ4ᵀ, Φ2ᵀ, Φ20, Φ3]]ᵀ and
χ_i = [ω_Niᵀ, ω_θiᵀ, ωᵀ]ᵀ, ω = [ω4ᵀ, ω2ᵀ, yᵀ, rᵀ]ᵀ (φ_iᵀχ_i = θ_Niᵀω_Ni + ud_i = 0 while the inverse is
not saturated):

    ē = ξm(s) h(s)[y − ym],  ηi = [ē1, …, ē_{i−1}]ᵀ                              (8.2.16)-(8.2.19)
    ζi = h(s)[χi],  ξi = φiᵀζi − h(s)[φiᵀχi]
    ε1 = ē1 + d1 ξ1,   εi = ēi + θiᵀηi + di ξi                                     (8.2.21)
    θ̇i = −Γθ εi ηi / m²,  φ̇i = −sign(di*) Γφ εi ζi / m²,  ḋi = −γ εi ξi / m²      (8.2.23)-(8.2.25)
    m² = 1 + Σ ζiᵀζi + Σ ξi² + Σ ηiᵀηi

with the parameter projection of §8.2.2 on θ_Ni: θ_i1 ≥ theta1_min > 0, so the inverse never divides
by zero or changes sign. One filter h(s) = 1/(s + λ)^ρ̄ serves every row (the text's fi = h⁻¹ of degree
max{deg di, deg ξm,kl}: with a diagonal ξm of one degree, the same for all i). Run digitally as
fcc_service.ct_mrac: v(k) out, then every ODE integrated over the sample by RK4 with v, ω_N, r held and
y extrapolated from the last two samples inside F(s)[y].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fcc_service import ct_mrac, design, filter_bank, output_feedback


@dataclass(frozen=True)
class SjaMracConfig:
    a: tuple[float, ...] = (1.0, 1.0)           # ξm,i(s) = (s + ai)^ρi (§8.3: (s+1)²)
    h_pole: float = 8.0                          # h(s) = 1/(s + λ)^ρ̄
    nu_bound: int = 0                            # ν̄0 (0: the design model's observability index)
    f_pole: float = 2.0                          # Λ(s) = (s + f_pole)^{ν̄0−1}
    gamma_phi: float = 30.0                      # Γφi = gamma_phi · I
    gamma_theta: float = 10.0                    # Γθi = gamma_theta · I
    gamma_d: float = 10.0                        # γi
    theta_n0: tuple[tuple[float, float], ...] = ((1.0, 1.0), (1.0, 1.0))   # θ_Ni(0) = [θ_i1, θ_i2]
    theta1_min: float = 0.1                      # projection θ_i1 ≥ theta1_min
    margin: float = 0.05                         # the inverse needs θ_i2 − ud_i ≥ margin
    adapt: bool = True
    substeps: int = 1


def sja(theta1: np.ndarray, theta2: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The SJA's virtual deflection u = θ2 − θ1 / v (8.1.13)."""
    return np.asarray(theta2) - np.asarray(theta1) / np.asarray(v)


class SjaCompensatingMRAC:
    """step(Δx, r) → (v, e, ym): the SJA inputs v for the measured output C Δx and reference r."""

    def __init__(self, A, B, C, period_s: float, config: SjaMracConfig | None = None):
        cfg = config or SjaMracConfig()
        A, B, C = (np.asarray(m, dtype=float) for m in (A, B, C))
        self.M, self.C, self.period_s, self.cfg = C.shape[0], C, float(period_s), cfg
        report = ct_mrac.check(A, B, C, "nominal", ct_mrac.far_zero_radps(period_s))
        if report.problems:
            raise design.DesignError(report.problems[0])
        theta_n = np.array(cfg.theta_n0, dtype=float)
        if theta_n.shape != (self.M, 2) or np.any(theta_n[:, 0] < cfg.theta1_min) or not cfg.theta1_min > 0:
            raise design.DesignError(f"chapter 8: theta_n0 needs {self.M} pairs [θ_i1, θ_i2] with θ_i1 >= "
                                     f"theta1_min > 0, got {cfg.theta_n0}")
        self.a, self.degrees = np.asarray(cfg.a, dtype=float), report.relative_degrees
        signs = design.ds_signs(report.minor_signs)
        nominal = ct_mrac.matching_gains(A, B, C, self.a, self.degrees, np.diag(signs).astype(float))
        n = A.shape[0]
        K1T, K2 = nominal.theta[:n].T, nominal.theta[n:n + self.M].T
        self.nu = int(cfg.nu_bound) or output_feedback.observability_index(A, C)
        T1, T2, T20 = output_feedback.matching(A, B, C, K1T, self.nu, cfg.f_pole)     # (8.2.1)
        L, D, U = design.ldu(nominal.kp)
        Phi1T = U @ T1                                                               # (8.2.5)
        blocks = [Phi1T[:, k * self.M:(k + 1) * self.M] for k in range(self.nu - 1)]
        ThetaNT = np.zeros((self.M, 2 * self.M))                                     # diag{θ_N1ᵀ, …}
        for i in range(self.M):
            ThetaNT[i, 2 * i:2 * i + 2] = theta_n[i]
        Phi4T = -np.hstack([b @ ThetaNT for b in blocks])                            # (8.2.10)
        Phi0 = np.eye(self.M) - U
        rows = np.hstack([Phi4T, U @ T2, U @ T20, U @ K2])                           # ω = [ω4, ω2, y, r]
        self.phi = []                                                                 # φ_i = [θ_Ni, φ_θi, row i]
        for i in range(self.M):
            phi_theta = np.concatenate([-Phi0[i, j] * theta_n[j] for j in range(i + 1, self.M)] or [np.zeros(0)])
            self.phi.append(np.concatenate([theta_n[i], phi_theta, rows[i]]))
        self.sign_d = np.array(signs, dtype=float)
        self.d = np.diag(D).copy()                                                    # d_i(0) = d_i* of the design
        self.theta_lower = np.linalg.inv(L) - np.eye(self.M)                          # Θ0* = L⁻¹ − I
        self.dim_omega = rows.shape[1]
        F_theta = output_feedback.regressor_filters(2 * self.M, self.nu, cfg.f_pole)
        F_y = output_feedback.regressor_filters(self.M, self.nu, cfg.f_pole)
        h = ([1.0], filter_bank.repeated_pole(cfg.h_pole, max(self.degrees)))
        xi_m = [filter_bank.repeated_pole(ai, d) for ai, d in zip(self.a, self.degrees)]
        self.filters = filter_bank.FilterBank(
            [(f"zeta{i}", [h] * p.size) for i, p in enumerate(self.phi)]
            + [("h_phichi", [h] * self.M), ("ebar", [(x, h[1]) for x in xi_m]), ("ym", [([1.0], x) for x in xi_m]),
               ("omega4", F_theta), ("omega2", F_y)])
        self.z = np.zeros(self.filters.size)
        self._dy_last = None
        self.saturated_samples = 0
        self.k = 0

    def _controls(self, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray, list]:
        """(8.2.12) then (8.1.14), rows M … 1: v, ω_N (stacked), and each row's χ_i."""
        v, omega_n = np.zeros(self.M), np.zeros(2 * self.M)
        for i in reversed(range(self.M)):
            theta1, theta2 = self.phi[i][:2]
            later = omega_n[2 * (i + 1):]                                   # ω_θi = [ω_N,i+1, …, ω_NM]
            ud = self.phi[i][2:2 + later.size] @ later + self.phi[i][2 + later.size:] @ omega
            room = theta2 - ud
            if room < self.cfg.margin:
                room = self.cfg.margin
                self.saturated_samples += 1
            v[i] = theta1 / room
            omega_n[2 * i:2 * i + 2] = [1.0 / v[i], -1.0]
        chis = [np.concatenate([omega_n[2 * i:], omega]) for i in range(self.M)]
        return v, omega_n, chis

    def _signals(self, z, phi, d, theta_lower, e):
        fl = self.filters
        ebar = fl.output("ebar", z, e)
        zetas = [fl.output(f"zeta{i}", z) for i in range(self.M)]
        xi = np.array([p @ zeta for p, zeta in zip(phi, zetas)]) - fl.output("h_phichi", z)
        epsilon = ebar + np.tril(theta_lower, -1) @ ebar + d * xi                        # (8.2.21)
        m2 = 1.0 + sum(zeta @ zeta for zeta in zetas) + xi @ xi + sum(ebar[:i] @ ebar[:i] for i in range(1, self.M))
        return epsilon, m2, zetas, xi, ebar

    def _rhs(self, state, dy, v_in, slope):
        z, *phi, d, theta_lower, tau = state
        fl = self.filters
        ym = fl.output("ym", z)
        e = dy + slope * tau - ym
        vin = v_in.copy()
        vin[fl.group["ebar"]] = e
        vin[fl.group["omega2"]] += np.tile(slope * tau, self.nu - 1)
        dz = fl.derivative(z, vin)
        if not self.cfg.adapt:
            return (dz, *[0.0 * p for p in phi], 0.0 * d, 0.0 * theta_lower, 1.0)
        epsilon, m2, zetas, xi, ebar = self._signals(z, phi, d, theta_lower, e)
        dphi = []
        for i in range(self.M):
            step = -self.sign_d[i] * self.cfg.gamma_phi * epsilon[i] * zetas[i] / m2          # (8.2.24)
            if phi[i][0] <= self.cfg.theta1_min and step[0] < 0:                               # projection
                step[0] = 0.0
            dphi.append(step)
        dlower = np.zeros_like(theta_lower)
        for i in range(1, self.M):                                                             # (8.2.23)
            dlower[i, :i] = -self.cfg.gamma_theta * epsilon[i] * ebar[:i] / m2
        dd = -self.cfg.gamma_d * epsilon * xi / m2                                             # (8.2.25)
        return (dz, *dphi, dd, dlower, 1.0)

    def step(self, dx: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        fl = self.filters
        dy, r = self.C @ np.asarray(dx, dtype=float), np.asarray(r, dtype=float)
        omega = np.concatenate([fl.output("omega4", self.z), fl.output("omega2", self.z), dy, r])
        v, omega_n, chis = self._controls(omega)
        vin = np.zeros(fl.inputs)
        for i, chi in enumerate(chis):
            vin[fl.group[f"zeta{i}"]] = chi
        vin[fl.group["h_phichi"]] = [p @ chi for p, chi in zip(self.phi, chis)]
        vin[fl.group["ym"]] = r
        vin[fl.group["omega4"]] = np.tile(omega_n, self.nu - 1)
        vin[fl.group["omega2"]] = np.tile(dy, self.nu - 1)
        slope = np.zeros(self.M) if self._dy_last is None else (dy - self._dy_last) / self.period_s
        self._dy_last = dy
        ym = fl.output("ym", self.z)
        state = (self.z, *self.phi, self.d, self.theta_lower, 0.0)
        self.z, *phi, self.d, self.theta_lower, _ = filter_bank.rk4(
            lambda s: self._rhs(s, dy, vin, slope), state, self.period_s, self.cfg.substeps)
        for p in phi:
            p[0] = max(p[0], self.cfg.theta1_min)                                              # projection
        self.phi = phi
        self.k += 1
        return v, dy - ym, ym
