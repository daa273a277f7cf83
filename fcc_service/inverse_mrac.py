"""Adaptive output-feedback compensation of an actuator nonlinearity with an adaptive inverse,
dissertation chapter 8 (pure core).

Plant (8.1.1)-(8.1.4): ẋ = A x + B u, y = C x, u = N(v) not measured; objective y → ym = Wm(s)[r],
Wm = ξm⁻¹ diagonal. Each channel's nonlinearity is parametrised as u_i = −θ*_Niᵀ ω*_Ni + a*_i and its
inverse as ud_i = −θ_Niᵀ ω_Ni + a_i (2.1.19)-(2.1.22), the "minus" convention read throughout (the text
mixes signs, docs/theory.md, T8), with a = 0 for both nonlinearities here:
- `SjaInverse`, the chapter's synthetic-jet actuator (8.1.13)-(8.1.14): u_i = θ*_i2 − θ*_i1 / v_i,
  v_i > 0 the squared peak-to-peak voltage; inverse v_i = θ_i1 / (θ_i2 − ud_i), θ_Ni = [θ_i1, θ_i2]ᵀ,
  ω_Ni = [1/v_i, −1]ᵀ, exact (d_N ≡ 0).
- `DeadZoneInverse`, the dead-zone the text only cites ([83], (2.1.18)), in the form of those
  references (Tao and Kokotović): u = m_r (v − b_r) for v ≥ b_r, 0 between, m_l (v − b_l) for v ≤ b_l;
  θ_N = [m_r, m_r b_r, m_l, m_l b_l], inverse v = (ud + θ_N2)/θ_N1 for ud > 0, (ud + θ_N4)/θ_N3 for
  ud < 0, 0 for ud = 0, ω_N = [−χ_r v, χ_r, −χ_l v, χ_l]ᵀ with χ_r, χ_l the inverse's own region
  indicators. u − ud = θ̃_Nᵀω_N + d_N with d_N = θ*_Nᵀ(ω_N − ω*_N) (2.1.23)-(2.1.24) nonzero only
  while the estimated and true break points disagree about v: bounded, as Thm 8.2.1 needs.

Controller (8.2.12), with Kp = L D* U (LDU, D* = diag{d_i*}) and Φ* = U Θ* of chapter 5's matching
(8.2.1) = (5.3.4) (built from the state-feedback gains as in fcc_service.output_feedback):

    ud = [φ_θ1ᵀω_θ1, …, φ_θ,M−1ᵀω_θ,M−1, 0]ᵀ + Φ4ᵀω4 + Φ2ᵀω2 + Φ20 y + Φ3 r            (8.2.12)
    ω_θi = [ω_N,i+1ᵀ, …, ω_NMᵀ]ᵀ (8.2.9),  ω4 = Aθ(s)/Λ(s)[ω_N] (8.2.10),  ω2 = F(s)[y]

with nominal φ*_θi = [−φ*_ij θ*_Njᵀ]_{j>i}, Φ4*ᵀ = −[Φ11*ᵀΘ*_Nᵀ, …, Φ1,ν−1*ᵀΘ*_Nᵀ]. The SJA's a_N = 0, so
ω40 = F(s)[a_N] and the a_j entries of ω_θi vanish and are left out. Row i needs ω_Nj for j > i only:
ud_M, v_M, then ud_{M−1}, …, ud_1 (no algebraic loop). Where θ_i2 − ud_i < `margin` the inverse
saturates at v_i = θ_i1/margin (SJA; the text's opposite-panel sign split is not modelled: one SJA per
channel gives u_i < θ*_i2 only); the excess enters φ_iᵀχ_i below, as it must.

Error model and laws (8.2.14)-(8.2.25), φ_i = [θ_Niᵀ, φ_θiᵀ, row i of [Φ4ᵀ, Φ2ᵀ, Φ20, Φ3]]ᵀ and
χ_i = [ω_Niᵀ, ω_θiᵀ, ωᵀ]ᵀ, ω = [ω4ᵀ, ω2ᵀ, yᵀ, rᵀ]ᵀ (φ_iᵀχ_i = θ_Niᵀω_Ni + ud_i = 0 while the inverse is
not saturated):

    ē = ξm(s) h(s)[y − ym],  ηi = [ē1, …, ē_{i−1}]ᵀ                              (8.2.16)-(8.2.19)
    ζi = h(s)[χi],  ξi = φiᵀζi − h(s)[φiᵀχi]
    ε1 = ē1 + d1 ξ1,   εi = ēi + θiᵀηi + di ξi                                     (8.2.21)
    θ̇i = −Γθ εi ηi / m²,  φ̇i = −sign(di*) Γφ εi ζi / m²,  ḋi = −γ εi ξi / m²      (8.2.23)-(8.2.25)
    m² = 1 + Σ ζiᵀζi + Σ ξi² + Σ ηiᵀηi

with the parameter projection of §8.2.2 on θ_Ni (each inverse's `lower`/`upper` bounds: the SJA's
θ_i1 and the dead-zone's slopes ≥ theta1_min > 0, its break-point products of the right sign), so
the inverse never divides by zero or changes sign. One filter h(s) = 1/(s + λ)^ρ̄ serves every row (the text's fi = h⁻¹
of degree max{deg di, deg ξm,kl}: with a diagonal ξm of one degree, the same for all i). Run digitally as
fcc_service.ct_mrac: v(k) out, then every ODE integrated over the sample by RK4 with v, ω_N, r held and
y extrapolated from the last two samples inside F(s)[y].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fcc_service import ct_mrac, design, filter_bank, kernels, output_feedback
from fcc_service.law import ContinuousTimeLaw, MracStep


class SjaInverse:
    """The synthetic-jet actuator (8.1.13) and its inverse (8.1.14); θ_N = [θ1, θ2], ω_N = [1/v, −1]."""

    size = 2

    @staticmethod
    def plant(theta: np.ndarray, v: float) -> float:
        return theta[1] - theta[0] / v

    @staticmethod
    def bounds(theta1_min: float) -> tuple[np.ndarray, np.ndarray]:
        return np.array([theta1_min, -np.inf]), np.array([np.inf, np.inf])

    @staticmethod
    def invert(theta: np.ndarray, ud: float, margin: float) -> tuple[float, np.ndarray, bool]:
        """v, ω_N and whether the inverse saturated (θ2 − ud < margin: u ≥ θ2 is out of reach)."""
        room = theta[1] - ud
        saturated = room < margin
        v = theta[0] / (margin if saturated else room)
        return v, np.array([1.0 / v, -1.0]), saturated


class DeadZoneInverse:
    """The dead-zone u = m_r (v − b_r) | 0 | m_l (v − b_l) and its inverse (module docstring);
    θ_N = [m_r, m_r b_r, m_l, m_l b_l] (b_l ≤ 0 ≤ b_r), ω_N = [−χ_r v, χ_r, −χ_l v, χ_l]."""

    size = 4

    @staticmethod
    def plant(theta: np.ndarray, v: float) -> float:
        m_r, b_r, m_l, b_l = theta[0], theta[1] / theta[0], theta[2], theta[3] / theta[2]
        return m_r * (v - b_r) if v >= b_r else (m_l * (v - b_l) if v <= b_l else 0.0)

    @staticmethod
    def bounds(theta1_min: float) -> tuple[np.ndarray, np.ndarray]:
        return np.array([theta1_min, 0.0, theta1_min, -np.inf]), np.array([np.inf, np.inf, np.inf, 0.0])

    @staticmethod
    def invert(theta: np.ndarray, ud: float, margin: float) -> tuple[float, np.ndarray, bool]:
        if ud > 0:
            v = (ud + theta[1]) / theta[0]
            return v, np.array([-v, 1.0, 0.0, 0.0]), False
        if ud < 0:
            v = (ud + theta[3]) / theta[2]
            return v, np.array([0.0, 0.0, -v, 1.0]), False
        return 0.0, np.zeros(4), False


INVERSES: dict[str, type[SjaInverse | DeadZoneInverse]] = {"sja": SjaInverse, "dead_zone": DeadZoneInverse}


@dataclass(frozen=True)
class InverseMracConfig:
    """Tunables ([fcc.inverse]); the text prints none for §8.3 (docs/theory.md, T9)."""

    nonlinearity: str = "dead_zone"              # "sja" | "dead_zone" (INVERSES)
    a: tuple[float, ...] = (2.0, 1.0)            # ξm,i(s) = (s + ai)^ρi (§8.3: (s+1)²; chapter 5's (s+2)² for pitch)
    h_pole: float = 8.0                          # h(s) = 1/(s + λ)^ρ̄
    nu_bound: int = 0                            # ν̄0 (0: the design model's observability index)
    f_pole: float = 2.0                          # Λ(s) = (s + f_pole)^{ν̄0−1}
    gamma_phi: float = 1000.0                    # Γφi = gamma_phi · I
    gamma_theta: float = 300.0                   # Γθi = gamma_theta · I
    gamma_d: float = 300.0                       # γi
    theta_n0: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 1.0, 0.0), (1.0, 0.0, 1.0, 0.0))   # θ_Ni(0)
    theta1_min: float = 0.1                      # projection: SJA θ_i1, dead-zone slopes ≥ theta1_min
    margin: float = 0.05                         # SJA: the inverse needs θ_i2 − ud_i ≥ margin
    init_fraction: float = 1.0                   # Φ(0) = this × the nominal (with θ_N(0))
    adapt: bool = True
    substeps: int = 1


class InverseCompensatingMRAC(ContinuousTimeLaw):
    """Same interface as the other laws: step(Δx, r) → MracStep (du = v, the nonlinearity's inputs
    about trim), reengage, parameter_norms; FTC_GAMMA_SCL scales Γφ."""

    ADAPTATION_GAIN = "gamma_phi"

    def __init__(self, A, B, C, period_s: float, config: InverseMracConfig | None = None):
        cfg = config or InverseMracConfig()
        A, B, C = (np.asarray(m, dtype=float) for m in (A, B, C))
        self.M, self.C, self.period_s, self.cfg = C.shape[0], C, float(period_s), cfg
        report = ct_mrac.check(A, B, C, "nominal", ct_mrac.far_zero_radps(period_s))
        if report.problems:
            raise design.DesignError(report.problems[0])
        if cfg.nonlinearity not in INVERSES:
            raise design.DesignError(f"chapter 8: nonlinearity must be one of {list(INVERSES)}, "
                                     f"got {cfg.nonlinearity!r}")
        self.inverse = INVERSES[cfg.nonlinearity]
        n_i = self.inverse.size
        theta_n = np.array(cfg.theta_n0, dtype=float)
        self.lower, self.upper = self.inverse.bounds(cfg.theta1_min)
        if (not cfg.theta1_min > 0 or theta_n.shape != (self.M, n_i)
                or np.any(theta_n < self.lower) or np.any(theta_n > self.upper)):
            raise design.DesignError(f"chapter 8: theta_n0 needs {self.M} rows of {n_i} values within the projection "
                                     f"bounds {self.lower.tolist()} .. {self.upper.tolist()}, got {cfg.theta_n0}")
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
        ThetaNT = np.zeros((self.M, n_i * self.M))                                   # diag{θ_N1ᵀ, …}
        for i in range(self.M):
            ThetaNT[i, n_i * i:n_i * (i + 1)] = theta_n[i]
        Phi4T = -np.hstack([b @ ThetaNT for b in blocks])                            # (8.2.10)
        Phi0 = np.eye(self.M) - U
        f = cfg.init_fraction
        rows = f * np.hstack([Phi4T, U @ T2, U @ T20, U @ K2])                       # ω = [ω4, ω2, y, r]
        self.dim_omega = rows.shape[1]
        self.phi = []                                                                 # φ_i = [θ_Ni, φ_θi, row i]
        for i in range(self.M):
            phi_theta = [-f * Phi0[i, j] * theta_n[j] for j in range(i + 1, self.M)]  # (8.2.9)
            self.phi.append(np.concatenate([theta_n[i], *phi_theta, rows[i]]))
        self.sign_d = np.array(signs, dtype=float)
        self.d = f * np.diag(D)                                                       # d_i* of the design
        self.theta_lower = f * (np.linalg.inv(L) - np.eye(self.M))                    # Θ0* = L⁻¹ − I
        self.gamma_phi = self.gamma_phi_design = float(cfg.gamma_phi)
        self.adapt = bool(cfg.adapt)
        F_theta = output_feedback.regressor_filters(n_i * self.M, self.nu, cfg.f_pole)
        F_y = output_feedback.regressor_filters(self.M, self.nu, cfg.f_pole)
        h = ([1.0], filter_bank.repeated_pole(cfg.h_pole, max(self.degrees)))
        xi_m = [filter_bank.repeated_pole(ai, d) for ai, d in zip(self.a, self.degrees)]
        self.filters = filter_bank.FilterBank(
            [(f"zeta{i}", [h] * p.size) for i, p in enumerate(self.phi)]
            + [("h_phichi", [h] * self.M), ("ebar", [(x, h[1]) for x in xi_m]), ("ym", [([1.0], x) for x in xi_m]),
               ("omega4", F_theta), ("omega2", F_y)])
        self.z = np.zeros(self.filters.size)
        self._groups = np.array([(self.filters.group[g].start, self.filters.group[g].stop)
                                 for g in kernels().INVERSE_GROUPS], dtype=np.int64)
        self._phi_starts = np.concatenate([[0], np.cumsum([p.size for p in self.phi])]).astype(np.int64)
        self._dy_last = None
        self.saturated_samples = 0
        self.k = 0

    def _controls(self, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray, list]:
        """(8.2.12) then the inverse, rows M … 1: v, ω_N (stacked), and each row's χ_i."""
        n_i = self.inverse.size
        v, omega_n = np.zeros(self.M), np.zeros(n_i * self.M)
        for i in reversed(range(self.M)):
            later = omega_n[n_i * (i + 1):]                                 # ω_θi = [ω_N,i+1, …, ω_NM]
            ud = self.phi[i][n_i:n_i + later.size] @ later + self.phi[i][n_i + later.size:] @ omega
            v[i], omega_n[n_i * i:n_i * (i + 1)], saturated = self.inverse.invert(self.phi[i][:n_i], ud,
                                                                                  self.cfg.margin)
            self.saturated_samples += saturated
        chis = [np.concatenate([omega_n[n_i * i:], omega]) for i in range(self.M)]
        return v, omega_n, chis

    def step(self, dx: np.ndarray, r: np.ndarray) -> MracStep:
        """Sample k: Δx(k) (only Δy = C Δx is used), r(k) in; v(k) out; the ODEs integrated to (k+1)T."""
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
        slope = self.dy_slope(dy)
        ym = fl.output("ym", self.z)
        x = kernels().inverse_pack(self.z, self.phi, self.d, self.theta_lower)
        epsilon, m2, *_ = kernels().inverse_signals(x, dy - ym, fl.H, fl.J, self._groups, self.M, self._phi_starts)
        n_i = self.inverse.size
        x = kernels().inverse_rk4(x, self.period_s, self.cfg.substeps, dy, vin, slope, fl.F, fl.G, fl.H, fl.J,
                               self._groups, self.M, self.nu, self._phi_starts, n_i, self.sign_d, self.lower,
                               self.upper, float(self.gamma_phi), float(self.cfg.gamma_theta), float(self.cfg.gamma_d),
                               self.adapt)
        self.z, phi, self.d, self.theta_lower = kernels().inverse_unpack(x, fl.size, self.M, self._phi_starts)
        for p in phi:
            p[:n_i] = np.clip(p[:n_i], self.lower, self.upper)                                # projection
        self.phi = phi
        self.k += 1
        return MracStep(du=v, e=dy - ym, ym=ym, epsilon=epsilon, m2=m2)

    def parameter_norms(self) -> dict:
        """Θ's place holds the rows φi of (8.2.12), Ψ's the estimates d of the LDU factor."""
        return {"theta_norm": float(np.sqrt(sum(p @ p for p in self.phi))), "psi_norm": float(np.linalg.norm(self.d)),
                "theta2_norm": design.lower_norm(self.theta_lower)}
