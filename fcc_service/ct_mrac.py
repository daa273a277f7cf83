"""Continuous-time state-feedback MRAC for output tracking, dissertation chapters 3-4 (pure core).

Plant (4.1.4)-(4.1.5): Δẋ = A Δx + B Δu + f0, Δy = C Δx; A, B, f0 unknown, piecewise constant
(f0 = 0 is chapter 3). Reference model Δym = Wm(s)[r], Wm = ξm⁻¹ with the diagonal interactor
ξm(s) = diag{(s + ai)^ρi} (ρi the relative degrees; the GTM's θ, ψ have ρi = 2, §3.5, §4.4:
ξm = diag{(s+1)², (s+1)²}). Filter h(s) = 1/(s + λ)^ρ̄, ρ̄ = max ρi, so ξm h is proper (§3.3).
Chapter 11's self-stabilising controller (11.3.1)-(11.3.12) is this law with the offset term.

    Δu    = Θᵀ ω,  ω = [Δxᵀ, rᵀ, 1]ᵀ,  Θᵀ = [K1ᵀ K2 k3]            (3.2.1), (4.3.1)
    e     = Δy − Δym,  ē = ξm(s) h(s)[e]                             (3.3.8)
    ζ     = h(s)[ω],  ξ = Θᵀ ζ − h(s)[Δu]                             (3.3.12)
    ε     = [0, θ2ᵀη2, …, θMᵀηM]ᵀ + Ψ ξ + ē,  ηi = [ē1 … ē_{i−1}]ᵀ    (3.3.11)
    θ̇i    = −Γθi εi ηi / m²                                           (3.3.14) = (4.3.19)
    Θ̇ᵀ    = −Ds ε ζᵀ / m²                                             (3.3.15) = (4.3.20)
    Ψ̇     = −Γ ε ξᵀ / m²                                              (3.3.16) = (4.3.21)
    m²    = 1 + ζᵀζ + ξᵀξ + Σ ηiᵀηi                                   (4.3.22)

Nominal gains (2.4.17) with ξm,i(s)[yi] = ci (A + ai I)^ρi Δx + ci A^{ρi−1} B Δu for relative degree
ρi: K1*ᵀ = −Kp⁻¹ K0 (rows of K0: ci (A + ai I)^ρi), K2* = Kp⁻¹, Kp rows ci A^{ρi−1} B (3.2.3)-(3.2.5);
k3* = −Kp⁻¹ [ci (A + ai I)^{ρi} (A + B K1*ᵀ)⁻¹ f0 ...] is not needed: f0 = 0 at a trim, k3(0) = 0
(docs/theory.md, T6), and the law adapts k3 when damage makes f0 ≠ 0 (4.3.3)-(4.3.9).

Chapter 9 (adaptive disturbance rejection, `disturbance_freqs_radps`): the plant gains Bd d(t) with
d = Φ*ᵀΨ(t), Ψ = [1, sin ω1 t, cos ω1 t, …] of known frequencies (9.1.1)-(9.1.2), (9.2.32); the law is
the one above with ω = [Δxᵀ, rᵀ, ω3ᵀ]ᵀ and the same adaptive laws (9.3.1), (9.3.18)-(9.3.20). The text's
ω3 = [(Aψ(s)/Λ(s)[Ψ])ᵀ, Ψᵀ]ᵀ (9.2.35) holds n·nψ filtered copies of Ψ besides Ψ; here ω3 = g·Ψ. The
reading: Ψ's span is closed under d/dt (a constant and sin/cos pairs), so Aψ(s)/Λ(s)[Ψ] = M Ψ plus a
term decaying as Λ's stable roots, and K3*ᵀω3 = K̄3ᵀΨ plus that vanishing term (a d that vanishes,
which the proof of Thm 9.3.1 absorbs). The filtered copies span no new signal after the transient, so
their rows (27 per output on the GTM's 9 states) could never be excited. The amplitude g > 0 (any
known Ψ serves (9.1.2)) sets how fast those rows adapt relative to the feedback rows (about g²; see
DISTURBANCE_REJECTION).

Discretisation for a digital FCC (the dissertation's laws are continuous): at each sample kT the
controller outputs Δu(k) = Θᵀ(kT) ω(k), then integrates its own ODEs - every filter, the reference
model and the three adaptive laws, i.e. the right-hand side of docs/theory.md, T7 - over
[kT, (k+1)T] by classical RK4 (`substeps` steps) with Δx(k), r(k) and Δu(k) held: the zero-order
hold the plant applies, and the commanded Δu in h(s)[Δu] as docs/theory.md, T2, requires. Inside a sample
the held Δu differs from Θᵀ(t)ω by O(T·Θ̇), an error the continuous proofs do not cover; it
vanishes as T → 0 (tests/test_ct_mrac.py shows the chapter-4 tracking at T = 0.01 and 0.02 s).
With output feedback (chapter 5) the filter F(s)[Δy] is fed Δy extrapolated through the sample from
the last two samples, Δy(k) + (Δy(k) − Δy(k−1)) τ/T (causal): its nominal gains Θ2* are large
(entries near 2000 on the GTM), and a held Δy left 0.29° RMS of heading error on (4.4.1) with the
fixed nominal gains and a sinusoidal reference, against 0.012° extrapolated (the state-feedback
law's own figure).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy import linalg

from fcc_service import design, filter_bank, kernels, output_feedback
from ftc_aircraft import conditions
from fcc_service.law import ContinuousTimeLaw, MracStep


# ci A^{k−1} B below this (relative) counts as zero: a model recovered from the nonlinear GTM's
# sampled linearisation has C B ≈ 3e-8 ‖C‖‖B‖ (rounding), where the physics says exactly 0 (θ, ψ
# are kinematic states: relative degree 2, Kp = C A B ≈ diag{−1.087, −0.597} as (4.4.2))
RELATIVE_DEGREE_TOL = 1e-6


@dataclass(frozen=True)
class ContinuousMracConfig:
    """Tunables ([fcc.continuous]); defaults are the chapter-3/4 GTM values (§3.5.2, §4.4.1)."""

    a: tuple[float, ...] = (1.0, 1.0)          # ξm,i(s) = (s + ai)^ρi, ai > 0
    h_pole: float = 8.0                        # h(s) = 1/(s + λ)^ρ̄, λ > 0
    gamma: tuple[float, ...] = (30.0, 30.0)    # |Ds| = diag{γi}; signs from the leading minors of Kp
    Gamma: float = 10.0                        # Γ = Gamma · I
    Gamma_theta: float = 10.0                  # Γθi = Gamma_theta · I
    init_fraction: float = 0.8                 # Θ(0), Ψ(0), θi(0) = this × nominal (k3(0) = 0)
    adapt: bool = True
    substeps: int = 1                          # RK4 steps per sample period
    feedback: str = "state"                    # "state" (3.2.1); "output": chapter 5's (5.3.1) on Δy only
    nu_bound: int = 0                          # output feedback: ν̄0 (0: the design model's observability index)
    f_pole: float = 2.0                        # output feedback: Λ(s) = (s + f_pole)^{ν̄0−1} (text silent)
    disturbance_freqs_radps: tuple[float, ...] = ()   # chapter 9: known frequencies ω_jk of d(t) (9.1.2)
    disturbance_basis_amplitude: float = 1.0   # g: chapter 9's known signals Ψ = g·[1, sin ω1 t, cos ω1 t, …]


FEEDBACKS = ("state", "output")

# Chapter 9's law as the FCC flies it by default (fcc.law = "disturbance"; frequencies are the user's):
# the known signals at amplitude g = 1000 with γ = 1 adapt the disturbance rows g² times faster than
# the feedback rows. With the chapter-4 values (g = 1, γ = 30) the rows for a constant-plus-0.5 rad/s
# gust on (4.4.1) had moved 2 % of the way to their matching values after 500 s (ζ = h[Ψ] and ē are
# 1/64 of Ψ and e through h = 1/(s+8)²), and raising γ alone moves the feedback rows instead
# (tests/test_disturbance_mrac.py has the study).
DISTURBANCE_REJECTION = ContinuousMracConfig(gamma=(1.0, 1.0), init_fraction=1.0, disturbance_basis_amplitude=1000.0)


def from_sampled(Ad, Bd, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The continuous (A, B) whose exact zero-order-hold sampling at period_s is (Ad, Bd): the
    matrix logarithm of the augmented transition matrix [[Ad, Bd], [0, I]] divided by T."""
    Ad, Bd = np.asarray(Ad, dtype=float), np.asarray(Bd, dtype=float)
    n, m = Bd.shape
    aug = np.block([[Ad, Bd], [np.zeros((m, n)), np.eye(m)]])
    log = linalg.logm(aug) / period_s
    if np.max(np.abs(log.imag)) > 1e-8 * max(1.0, np.max(np.abs(log.real))):
        raise design.DesignError("the sampled model has no real continuous-time equivalent (eigenvalues of Ad "
                                 "on the negative real axis): the continuous-time law cannot be designed from it")
    log = log.real
    return log[:n, :n], log[:n, n:]


def check(A, B, C, name: str = "model", far_zero_radps: float = np.inf) -> conditions.Conditions:
    """The chapter-3/4 conditions (§3.1.2, §4.1): (A1) every transmission zero in Re s < 0;
    (A2) controllable, observable; (A3) relative degrees (any, diagonal interactor) with Kp
    nonsingular; (A4) the signs of its leading principal minors.
    far_zero_radps: zeros beyond it are dropped as numerically infinite. A model recovered from a
    sampled linearisation (from_sampled of the nonlinear GTM's) has kinematic rows of B at rounding
    level instead of exactly 0, which turns its infinite zeros into finite ones near 1e7 rad/s."""
    A, B, C = (np.asarray(m, dtype=float) for m in (A, B, C))
    problems = []
    zeros = conditions.transmission_zeros(A, B, C) if B.shape[1] == C.shape[0] else np.array([])
    zeros = zeros[np.abs(zeros) <= far_zero_radps]
    if B.shape[1] != C.shape[0]:
        problems.append(f"(A3): {B.shape[1]} inputs for {C.shape[0]} outputs: the design needs a square plant")
    unstable = zeros[zeros.real >= 0]
    if unstable.size:
        problems.append(f"(A1): transmission zeros in the closed right half-plane: "
                        f"{', '.join(f'{z:.4g}' for z in unstable)}")
    ctrb, obsv = conditions.controllable(A, B), conditions.observable(A, C)
    problems += [] if ctrb else ["(A2): (A, B) is not controllable"]
    problems += [] if obsv else ["(A2): (A, C) is not observable"]
    degrees, kp, signs = [], None, []
    try:
        degrees = conditions.relative_degrees(A, B, C, tol=RELATIVE_DEGREE_TOL)
        if B.shape[1] == C.shape[0]:                 # else (A3) is already reported
            kp = high_frequency_gain(A, B, C, degrees)
            signs = conditions.leading_minor_signs(kp)
    except design.DesignError as exc:
        problems.append(str(exc))
    return conditions.Conditions(name, zeros, ctrb, obsv, degrees, kp, signs, problems)


def far_zero_radps(period_s: float) -> float:
    """Beyond 100 × the sample rate [rad/s] a zero cannot matter to a law run at period_s."""
    return 100.0 / period_s


def high_frequency_gain(A, B, C, degrees) -> np.ndarray:
    """Kp with rows ci A^{ρi−1} B (3.2.3); DesignError when singular (A3)."""
    kp = np.array([C[i] @ np.linalg.matrix_power(A, d - 1) @ B for i, d in enumerate(degrees)])
    if abs(np.linalg.det(kp)) < 1e-14 * max(np.abs(kp).max(), 1e-300) ** kp.shape[0]:
        raise design.DesignError("(A3): Kp is singular")
    return kp


def matching_gains(A, B, C, a, degrees, Ds) -> design.MatchingGains:
    """Θ* = [K1*ᵀ, K2*, 0]ᵀ for f0 = 0 (2.4.17), and the LDS parameters Ψ* = Ds S, Θ0* = Ls⁻¹ − I
    of Kp = Ls Ds S (3.3.4)-(3.3.5)."""
    n, M = A.shape[0], C.shape[0]
    kp = high_frequency_gain(A, B, C, degrees)
    K0 = np.array([C[i] @ np.linalg.matrix_power(A + a[i] * np.eye(n), d) for i, d in enumerate(degrees)])
    kp_inv = np.linalg.inv(kp)
    theta = np.vstack([(-kp_inv @ K0).T, kp_inv.T, np.zeros((1, M))])
    Ls, S = design.lds(kp, Ds)
    return design.MatchingGains(theta=theta, psi=Ds @ S, theta_lower=np.linalg.inv(Ls) - np.eye(M), kp=kp)


def law_filters(dim_omega: int, a, degrees, lam: float, extra=()) -> filter_bank.FilterBank:
    """The law's filters: h(s) on each entry of ω (→ ζ) and of Δu (→ h[Δu]), ξm,i h on ei (→ ēi,
    biproper when ρi = ρ̄), Wm,i = 1/(s + ai)^ρi on ri (→ Δym,i); then the `extra` groups."""
    h = ([1.0], filter_bank.repeated_pole(lam, max(degrees)))
    xi_m = [filter_bank.repeated_pole(ai, d) for ai, d in zip(a, degrees)]
    return filter_bank.FilterBank([("zeta", [h] * dim_omega), ("hu", [h] * len(degrees)),
                                   ("ebar", [(x, h[1]) for x in xi_m]), ("ym", [([1.0], x) for x in xi_m]),
                                   *extra])


class ContinuousMRAC(ContinuousTimeLaw):
    """Chapters 3-5 (and 9): the law of fcc_service.law.ControlLaw in continuous time."""

    def __init__(self, A, B, C, period_s: float, minor_signs: list[int] | None = None,
                 config: ContinuousMracConfig | None = None):
        """A, B: the continuous-time design model (from_sampled of the operating point's).
        minor_signs: the design info's signs of the leading minors of Kp (A4), checked against the
        nominal model's; None takes the nominal model's."""
        cfg = config or ContinuousMracConfig()
        A, B, C = (np.asarray(m, dtype=float) for m in (A, B, C))
        self.n, self.M = A.shape[0], C.shape[0]
        self.C, self.period_s = C, float(period_s)
        report = check(A, B, C, "nominal", far_zero_radps(period_s))
        if report.problems:                    # refuse to start, naming the condition
            raise design.DesignError(report.problems[0])
        minor_signs = report.minor_signs if minor_signs is None else list(minor_signs)
        if report.minor_signs != minor_signs:
            raise design.DesignError(f"(A4): design info says the leading minors of Kp have signs {minor_signs}, "
                                     f"but the nominal model's Kp has {report.minor_signs}")
        self.a = np.asarray(cfg.a, dtype=float)
        gamma = np.asarray(cfg.gamma, dtype=float)
        if self.a.shape != (self.M,) or np.any(self.a <= 0) or gamma.shape != (self.M,) or np.any(gamma <= 0):
            raise design.DesignError(f"continuous law: a and gamma need {self.M} positive values each, "
                                     f"got {cfg.a}, {cfg.gamma}")
        if not (cfg.h_pole > 0 and cfg.Gamma > 0 and cfg.Gamma_theta > 0 and cfg.substeps >= 1):
            raise design.DesignError("continuous law: h_pole, Gamma, Gamma_theta must be > 0 and substeps >= 1")
        self.degrees = report.relative_degrees
        self.Ds = np.diag(np.array(design.ds_signs(minor_signs)) * gamma)
        design.check_sign_assumption(self.Ds, minor_signs)
        self.Ds_design = self.Ds.copy()                  # the operator's FTC_GAMMA_SCL scales Ds from it
        self.Gamma = cfg.Gamma * np.eye(self.M)
        self.Gamma_theta = cfg.Gamma_theta
        self.nominal = matching_gains(A, B, C, self.a, self.degrees, self.Ds)
        self.output_feedback = cfg.feedback == "output"
        extra: tuple = ()
        if cfg.feedback not in FEEDBACKS:
            raise design.DesignError(f"continuous law: feedback must be one of {list(FEEDBACKS)}, got {cfg.feedback!r}")
        if self.output_feedback:
            self.nu = int(cfg.nu_bound) or output_feedback.observability_index(A, C)
            if self.nu < 2 or not cfg.f_pole > 0:
                raise design.DesignError(f"continuous law: output feedback needs nu_bound >= 2 and f_pole > 0, got "
                                         f"{self.nu}, {cfg.f_pole}")
            K1T, K2 = self.nominal.theta[:self.n].T, self.nominal.theta[self.n:self.n + self.M].T
            T1, T2, T20 = output_feedback.matching(A, B, C, K1T, self.nu, cfg.f_pole)     # (5.3.4)
            theta = np.vstack([T1.T, T2.T, T20.T, K2.T, np.zeros((1, self.M))])          # Θ4(0) = 0
            self.nominal = dataclasses.replace(self.nominal, theta=theta)
            F = output_feedback.regressor_filters(self.M, self.nu, cfg.f_pole)
            extra = (("omega1", F), ("omega2", F))
        self.disturbance_freqs = np.asarray(cfg.disturbance_freqs_radps, dtype=float).reshape(-1)
        if self.disturbance_freqs.size and (self.output_feedback or not np.all(self.disturbance_freqs > 0)):
            raise design.DesignError("continuous law: disturbance_freqs_radps (chapter 9) need state feedback and "
                                     f"positive frequencies, got {cfg.disturbance_freqs_radps}")
        if not (np.isfinite(cfg.disturbance_basis_amplitude) and cfg.disturbance_basis_amplitude > 0):
            raise design.DesignError("continuous law: disturbance_basis_amplitude must be > 0, got "
                                     f"{cfg.disturbance_basis_amplitude}")
        self.basis_amplitude = float(cfg.disturbance_basis_amplitude)
        self.nominal = dataclasses.replace(self.nominal, theta=np.vstack(
            [self.nominal.theta, np.zeros((2 * self.disturbance_freqs.size, self.M))]))   # K3*(0) = 0: d unknown
        f = cfg.init_fraction
        self.Theta = f * self.nominal.theta
        self.Psi = f * self.nominal.psi
        self.theta_lower = f * self.nominal.theta_lower
        self.adapt = bool(cfg.adapt)
        self.substeps = int(cfg.substeps)
        self.filters = law_filters(self.Theta.shape[0], self.a, self.degrees, cfg.h_pole, extra)
        self.z = np.zeros(self.filters.size)
        self._groups = np.array([(g.start, g.stop) if isinstance(g, slice) else (-1, -1) for g in
                                 (self.filters.group.get(name) for name in kernels().CT_GROUPS)], dtype=np.int64)
        self._dy_last = None
        self.k = 0

    def _disturbance_basis(self) -> np.ndarray:
        """Ψ(t) = g·[1, sin ω1 t, cos ω1 t, …] at t = kT (9.2.32), the constant being chapter 4's."""
        wt = self.disturbance_freqs * self.k * self.period_s
        return self.basis_amplitude * np.concatenate([[1.0], np.column_stack([np.sin(wt), np.cos(wt)]).ravel()])

    def step(self, dx: np.ndarray, r: np.ndarray) -> MracStep:
        """Sample k: Δx(k), r(k) in; Δu(k) = Θᵀ(kT) ω(k) out; the ODEs integrated to (k+1)T."""
        dx, r = np.asarray(dx, dtype=float), np.asarray(r, dtype=float)
        fl = self.filters
        v = np.zeros(fl.inputs)
        if self.output_feedback:                                           # (5.3.1): ω = [ω1, ω2, Δy, r, 1]
            dy = self.C @ dx
            omega = np.concatenate([fl.output("omega1", self.z), fl.output("omega2", self.z), dy, r, [1.0]])
            v[fl.group["omega2"]] = np.tile(dy, self.nu - 1)
        else:
            omega = np.concatenate([dx, r, self._disturbance_basis()])
        du = self.Theta.T @ omega
        if self.output_feedback:
            v[fl.group["omega1"]] = np.tile(du, self.nu - 1)               # ω1 = F(s)[Δv0], the command sent
        v[fl.group["zeta"]], v[fl.group["hu"]], v[fl.group["ym"]] = omega, du, r
        cdx, p = self.C @ dx, self.Theta.shape[0]
        x = kernels().ct_pack(self.z, self.Theta, self.Psi, self.theta_lower)
        epsilon, m2, _, _, _, e, ym = kernels().ct_signals(x, cdx, fl.H, fl.J, self._groups, p, self.M)
        slope = self.dy_slope(cdx) if self.output_feedback else np.zeros(self.M)
        x = kernels().ct_rk4(x, self.period_s, self.substeps, cdx, v, slope, fl.F, fl.G, fl.H, fl.J, self._groups, p,
                          self.M, self.nu if self.output_feedback else 1, np.ascontiguousarray(self.Ds, dtype=float),
                          self.Gamma, float(self.Gamma_theta), self.adapt)
        self.z, self.Theta, self.Psi, self.theta_lower = kernels().ct_unpack(x, fl.size, p, self.M)
        self.k += 1
        return MracStep(du=du, e=e, ym=ym, epsilon=epsilon, m2=m2)

