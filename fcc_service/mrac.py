"""Discrete-time multivariable state-feedback MRAC, dissertation §7.3 (pure core, no I/O).

Plant (7.1.5): Δx(k+1) = A Δx(k) + B Δu(k) + f0, Δy = C Δx; A, B, f0 unknown and piecewise
constant (damage). Reference model (7.1.6): Δym = Wm(z)[r], Wm(z) = ξm(z)⁻¹, with the interactor
ξm(z) = diag{z^{ρ−1}(z + ai)} of degree ρ (§7.3 as printed: ρ = 1; ρ = 2 when a whole-sample loop
delay is part of the design model, design.with_input_delay). Filter h(z) = 1/(z^{ρ−1}(z + c)), of the
degree of ξm(z), |c| < 1, so that ξm(z)h(z) = diag{(z + ai)/(z + c)} for every ρ.

Per sample k, in this order (docs/theory.md, T3; causal: everything uses data up to k):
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
The adaptive law sees the *commanded* Δu (docs/theory.md, T2): any saturation is
applied outside, by the node, and counted there.

Robust modifications (the end of §7.3 names projection and switching σ; docs/theory.md, T4, gives
the standard forms; all three are off by default, so the laws above are unchanged):
- dead zone: no update while ‖ε(k)‖/m(k) ≤ dead_zone (noise and unmodelled dynamics below that
  level cannot drive the parameters);
- switching σ, per channel: channel i's parameters (column i of Θ, row i of Ψ, θi) get
  −σs,i(k)·gain·(P(k) − P(0)) (for Θ the gain is |Ds| = diag{γi}: the leak per sample is σs,i·γi,
  keep σ0·max γi well below 1), σs,i = 0 while the deviation of that piece ‖P − P(0)‖ ≤ M0,i,
  rising linearly to σ0 at 2 M0,i (leakage towards the nominal design, not towards zero: P(0) is
  the matching controller of the operating-point file). Per channel because one M0 on the whole
  of Θ cannot fit every damage case: the channel the damage hits needs a large ‖ΔΘ‖, the others
  only drift (README, robust options);
- projection: after each update Θ is pulled back onto the ball ‖Θ − Θ(0)‖_F ≤ projection_radius
  (Θ* of every damage case the design should cover must lie inside), and the held rows of Θ onto
  their design values (a projection onto the parameters the design treats as known).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fcc_service import design
from fcc_service.law import ControlLaw, MracStep
from ftc_aircraft import conditions
from ftc_bus.ranges import AtLeastOne, NonNegative, Positive


@dataclass
class MracConfig:
    """Tunables. γi > 0 are the magnitudes of Ds; their signs come from the design info (7.3.12).

    Defaults follow docs/theory.md, T5: γi = gamma_fraction / |Kp,ii| so that Ds S Ds ≈ fraction·I,
    Γ = I, Γθi = I, and Θ(0), Ψ(0), θi(0) = init_fraction × the nominal matching values.
    """

    a: tuple[float, ...] = (0.0, 0.0)          # ξm(z) = diag{z + ai}; ai = 0 gives Wm = 1/z (7.4.7).
                                               # Wm's DC gain is 1/(1 + ai): with ai ≠ 0, scale r by
                                               # (1 + ai) for ym to settle at r's level
    c: float = 0.0                             # h(z) = 1/(z + c)
    gamma: tuple[float, ...] | None = None     # None: gamma_fraction / |Kp,ii| of the nominal model
    gamma_fraction: Positive = 0.8
    Gamma: tuple[tuple[float, ...], ...] | None = None        # None: I
    Gamma_theta: float = 1.0                   # Γθi = Gamma_theta · I_{i−1}
    init_fraction: float = 0.8
    adapt: bool = True                         # False: the fixed-gain baseline, Δu = Θ(0)ᵀω for ever
                                               # (with init_fraction = 1, the nominal matching
                                               # controller (7.3.2), (7.3.7)–(7.3.8))
    interactor_degree: AtLeastOne = 1          # ρ of ξm(z) = diag{z^{ρ−1}(z + ai)}
    dead_zone: NonNegative = 0.0               # no update while ‖ε‖/m ≤ this (0: off)
    sigma0: NonNegative = 0.0                  # switching-σ leakage at ‖P − P(0)‖ ≥ 2 M0 (0: off)
    sigma_m0: float | tuple[float, ...] | None = None   # M0,i per channel (one number: every channel;
                                               # None: 1), on the deviation of each of its pieces
    projection_radius: NonNegative = 0.0       # ‖Θ − Θ(0)‖_F ≤ this (Θ's units; 0: off)


class DiscreteMRAC(ControlLaw):
    def __init__(self, A, B, C, minor_signs: list[int], config: MracConfig | None = None,
                 held_rows: tuple[int, ...] = (), row_weights=None):
        """held_rows: rows of Θ (entries of ω) held at Θ(0), a projection onto the parameters the
        design knows (the controller holds the gains of the delayed commands this way).
        row_weights: Γζ = diag(w), 0 < wj ≤ 1 per entry of ω (None: all 1), the adaptation gain of
        row j of Θ relative to the others ((7.3.23) in mrac_kernel._update)."""
        cfg = config or MracConfig()
        A, B, C = (np.asarray(m, dtype=float) for m in (A, B, C))
        self.n, self.M = A.shape[0], C.shape[0]
        if B.shape[1] != self.M:
            raise design.DesignError(f"square design needed: {B.shape[1]} inputs for {self.M} outputs")
        self.C = np.ascontiguousarray(C)
        self.a = np.asarray(cfg.a, dtype=float)
        self.c = float(cfg.c)
        if self.a.shape != (self.M,) or np.any(np.abs(self.a) >= 1):
            raise design.DesignError(f"ξm(z) = diag{{z + ai}} needs {self.M} values with |ai| < 1, got {cfg.a}")
        if not abs(self.c) < 1:
            raise design.DesignError(f"h(z) = 1/(z + c) needs |c| < 1, got {self.c}")

        self.degree = int(cfg.interactor_degree)
        if self.degree < 1:
            raise design.DesignError(f"interactor_degree must be >= 1, got {cfg.interactor_degree}")
        conditions.require(A, B, C, self.degree)    # (A1)-(A4) on the model it is given, or refuse
        kp_nominal = conditions.high_frequency_gain(A, B, C, self.degree)
        nominal_signs = conditions.leading_minor_signs(kp_nominal)
        if nominal_signs != list(minor_signs):
            raise design.DesignError(f"(A4): design info says the leading minors of Kp have signs {minor_signs}, "
                                     f"but the nominal model's Kp = CB has {nominal_signs}")
        gamma = (np.asarray(cfg.gamma, dtype=float) if cfg.gamma is not None
                 else cfg.gamma_fraction / np.abs(np.diag(kp_nominal)))
        if gamma.shape != (self.M,) or np.any(gamma <= 0):
            raise design.DesignError(f"γi must be {self.M} positive numbers, got {gamma.tolist()}")
        self.Ds = np.diag(np.array(design.ds_signs(list(minor_signs))) * gamma)
        design.check_sign_assumption(self.Ds, list(minor_signs))
        self.Ds_design = self.Ds.copy()
        self.Gamma = np.eye(self.M) if cfg.Gamma is None else np.asarray(cfg.Gamma, dtype=float)
        self.Gamma_theta = [cfg.Gamma_theta * np.eye(i - 1) for i in range(2, self.M + 1)]
        nominal = design.matching_gains(A, B, C, self.a, self.Ds, degree=self.degree)
        _, S_nominal = design.lds(kp_nominal, self.Ds)
        design.check_gain_bounds(self.Gamma, self.Gamma_theta, self.Ds, S_nominal)
        self.nominal = nominal
        self.adapt = bool(cfg.adapt)
        m0 = np.asarray(1.0 if cfg.sigma_m0 is None else cfg.sigma_m0, dtype=float)
        if m0.ndim > 1 or m0.size not in (1, self.M):
            raise design.DesignError(f"sigma_m0 must be one number or {self.M}, got {cfg.sigma_m0}")
        if cfg.dead_zone < 0 or cfg.sigma0 < 0 or np.any(m0 <= 0) or cfg.projection_radius < 0:
            raise design.DesignError("dead_zone, sigma0, projection_radius must be >= 0 and sigma_m0 > 0")
        self.dead_zone, self.sigma0 = cfg.dead_zone, cfg.sigma0
        self.updates_skipped = 0                            # samples inside the dead zone

        f = cfg.init_fraction
        self.Theta = f * nominal.theta                      # (n+M+1) × M
        self.Psi = f * nominal.psi                          # M × M
        self.theta_lower = f * nominal.theta_lower          # row i holds θiᵀ in columns < i
        self.initial = (self.Theta.copy(), self.Psi.copy(), self.theta_lower.copy())
        self.sigma_m0 = np.broadcast_to(m0, (self.M,)).copy()
        self.projection_radius = cfg.projection_radius
        self.held_rows = list(held_rows)
        dim_omega = self.n + self.M + 1
        self.row_weights = np.ones(dim_omega) if row_weights is None else np.asarray(row_weights, dtype=float)
        if self.row_weights.shape != (dim_omega,) or not np.all((self.row_weights > 0) & (self.row_weights <= 1)):
            raise design.DesignError(f"row weights must be {dim_omega} numbers in (0, 1], got {row_weights}")
        # h(z) = z^{−(ρ−1)} · 1/(z + c): rows oldest first, the ρ − 1 samples of delay, then the
        # first-order filter's state (newest, last)
        self._zeta_line = np.zeros((self.degree, dim_omega))
        self._phi_line = np.zeros((self.degree, self.M))
        self._r_line = np.zeros((self.degree - 1, self.M))    # r(k−ρ+1) … r(k−1)
        self.ym = np.zeros(self.M)                          # Δym(k)
        self.e_prev = np.zeros(self.M)
        self.ebar_prev = np.zeros(self.M)
        self.k = 0
        self.Gamma = np.ascontiguousarray(self.Gamma, dtype=float)
        self._gamma_theta = float(cfg.Gamma_theta)          # Γθi = γθ I
        self._held = np.array(self.held_rows, dtype=np.int64)

    @property
    def zeta(self) -> np.ndarray:
        """ζ(k) = h(z)[ω](k)."""
        return self._zeta_line[0]

    @property
    def phi(self) -> np.ndarray:
        """h(z)[Θᵀω](k)."""
        return self._phi_line[0]

    def step(self, dx: np.ndarray, r: np.ndarray) -> MracStep:
        """One sample: Δx(k), r(k) in; Δu(k) out; parameters advanced to k+1 (the equations of the
        module docstring, compiled: fcc_service.mrac_kernel.step)."""
        from fcc_service import mrac_kernel

        Theta0, Psi0, theta_lower0 = self.initial
        du, e, ym, epsilon, m2, updated = mrac_kernel.step(
            np.ascontiguousarray(dx, dtype=float), np.ascontiguousarray(r, dtype=float), self.C, self.a, self.c,
            self.Theta, self.Psi, self.theta_lower, self._zeta_line, self._phi_line, self._r_line, self.ym,
            self.e_prev, self.ebar_prev, self.adapt, float(self.dead_zone), np.ascontiguousarray(self.Ds, dtype=float),
            self.Gamma, self._gamma_theta, self.row_weights, float(self.sigma0), self.sigma_m0, Theta0, Psi0,
            theta_lower0, self._held, float(self.projection_radius))
        self.updates_skipped += self.adapt and not updated
        self.k += 1
        return MracStep(du=du, e=e, ym=ym, epsilon=epsilon, m2=m2)

    def reengage(self, output_offset: np.ndarray) -> None:
        """Restart the signal histories after a gap in the samples (the FCC was down and the plant
        flew on without it), keeping Θ, Ψ and θi (what the checkpoint is for). The filters h(z)
        restart from zero as at k = 0, and the reference model from the measured output Δy = CΔx,
        so that e(k) = 0 when control is taken back (bumpless). The dissertation has no restart:
        this is the stack's choice, not an equation of §7.3."""
        self._zeta_line[:] = 0.0
        self._phi_line[:] = 0.0
        self.ym = np.array(output_offset, dtype=float)
        self.e_prev = np.zeros(self.M)
        self.ebar_prev = np.zeros(self.M)

