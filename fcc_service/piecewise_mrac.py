"""Output-feedback MRAC for a piecewise-linear plant, dissertation chapter 10 (pure core).

Plant (10.1.4): Δẋ = A(t)Δx + B(t)Δu (+ disturbance), Δy = C Δx with (A, B) = (Ai, Bi) while the
mode indicator χi(t) = 1 (10.1.3); here a mode is an operating point of the flight (90 kt, then
100 kt: §11.4.2 case III's speed change), and the FCC knows which one it flies (the text assumes
χi known). Per mode i: its own parameters Θ(i), Ψ(i), θ(i)j, adapted while the mode is active and
held otherwise. With one F(s) for every mode (ν̄0 = the largest observability index, one Λ), the
regressor ω = [F(s)[Δu], F(s)[Δy], Δy, r, 1] of chapter 5 is the same signal in every mode:

    Δu     = Σi χi Θ(i)ᵀ ω                                                   (10.3.1)
    ē(i)   = ξm(s) h(s)[χi e],  η(i)j = [ē(i)1 … ē(i)j−1]ᵀ                     (10.3.5)-(10.3.6)
    ζi     = h(s)[χi ω],  ξi = Θ(i)ᵀ ζi − h(s)[χi Θ(i)ᵀ ω]                     (10.3.7)-(10.3.9)
    ε      = Σi ([0, θ(i)2ᵀη(i)2, …]ᵀ + ē(i)) + Σi Ψ(i) ξi                      (10.3.10)
    θ̇(i)j  = −Γθ η(i)j εj / m²,  Θ̇(i)ᵀ = −Dsi ε ζiᵀ / m² + Fi,  Ψ̇(i) = −Γ ε ξiᵀ / m²   (10.3.14)-(10.3.16)
    m²     = 1 + ms,  ṁs = −2δ0 ms + ‖Δu‖² + ‖Δy‖²,  ms(0) = 0                (10.3.17)

Fi is switching-σ on Θ(i) (the text requires a robust term, (10.3.8)'s d(t) being unparametrised,
and names projection or switching-σ): Fi = −σ(‖Θ(i) − Θ(i)(0)‖)(Θ(i) − Θ(i)(0)), σ ramping from 0
at M0 to σ0 at 2 M0, M0 = sigma_m0 · ‖Θ(i)(0)‖; σ0 = 0 turns it off. Each mode's Θ(i)(0) is its
design model's nominal (chapter 5's matching, fcc_service.output_feedback); Dsi has the signs of
its own Kpi's leading minors. Digital implementation as fcc_service.ct_mrac (RK4 over the sample,
inputs and χ held, F(s)[Δy] fed Δy extrapolated through the sample). The filters of an inactive mode are driven by zero
and decay (χi multiplies their inputs), as the text's do.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from fcc_service import design, filter_bank, kernels, output_feedback
from fcc_service.ct_mrac import ContinuousMRAC, ContinuousMracConfig, law_filters
from fcc_service.law import ContinuousTimeLaw, MracStep


@dataclass(frozen=True)
class PiecewiseConfig:
    """Chapter 10's own tunables ([fcc.piecewise]; the rest is [fcc.continuous])."""

    delta0: float = 0.05                       # δ0 of (10.3.17), 0 < δ0 < δ
    sigma0: float = 0.0                        # switching-σ leakage on Θ(i) (0: off)
    sigma_m0: float = 1.0                      # M0 = sigma_m0 · ‖Θ(i)(0)‖


class PiecewiseMRAC(ContinuousTimeLaw):
    """Same interface as the other laws (step, reengage, parameter_norms), plus set_mode(i)."""

    ADAPTATION_GAIN = "Ds_scale"              # the operator's FTC_GAMMA_SCL scales every mode's Ds

    def __init__(self, models, C, period_s: float, config: ContinuousMracConfig | None = None,
                 piecewise: PiecewiseConfig | None = None):
        """models: the continuous-time (A, B) of each mode, mode 0 first."""
        cfg = dataclasses.replace(config or ContinuousMracConfig(), feedback="output")
        pw = piecewise or PiecewiseConfig()
        C = np.asarray(C, dtype=float)
        if not models:
            raise design.DesignError("piecewise law: at least one mode")
        if not (pw.delta0 > 0 and pw.sigma0 >= 0 and pw.sigma_m0 > 0):
            raise design.DesignError("piecewise law: delta0 > 0, sigma0 >= 0, sigma_m0 > 0")
        nu = cfg.nu_bound or max(output_feedback.observability_index(A, C) for A, _ in models)
        cfg = dataclasses.replace(cfg, nu_bound=nu)
        # per-mode design checks and nominal parameters (not kept: the checkpoint pickles the law every sample)
        designs = [ContinuousMRAC(A, B, C, period_s, None, cfg) for A, B in models]
        first = designs[0]
        if any(d.degrees != first.degrees for d in designs):
            raise design.DesignError("(A4) of §10.1: every mode needs the same ξm (relative degrees differ)")
        self.C, self.M, self.n, self.nu, self.period_s = C, C.shape[0], C.shape[1], nu, float(period_s)
        self.a, self.degrees = first.a, first.degrees
        self.Theta = [d.Theta.copy() for d in designs]
        self.Theta0 = [d.Theta.copy() for d in designs]
        self.Psi = [d.Psi.copy() for d in designs]
        self.theta_lower = [d.theta_lower.copy() for d in designs]
        self.Ds = [d.Ds.copy() for d in designs]
        self._Ds_design = [d.copy() for d in self.Ds]
        self.Ds_scale_design, self._Ds_scale = 1.0, 1.0
        self.Gamma, self.Gamma_theta = first.Gamma, first.Gamma_theta
        self.delta0, self.sigma0 = float(pw.delta0), float(pw.sigma0)
        self.sigma_m = [pw.sigma_m0 * max(float(np.linalg.norm(t)), 1e-12) for t in self.Theta0]
        self.adapt, self.substeps = first.adapt, first.substeps
        modes = len(models)
        h = ([1.0], filter_bank.repeated_pole(cfg.h_pole, max(self.degrees)))
        xi_m_h = [(filter_bank.repeated_pole(ai, d), h[1]) for ai, d in zip(self.a, self.degrees)]
        F = output_feedback.regressor_filters(self.M, nu, cfg.f_pole)
        dim = self.Theta[0].shape[0]
        extra = [("omega1", F), ("omega2", F)]
        for i in range(1, modes):
            extra += [(f"zeta{i}", [h] * dim), (f"hu{i}", [h] * self.M), (f"ebar{i}", xi_m_h)]
        self.filters = law_filters(dim, self.a, self.degrees, cfg.h_pole, extra)   # mode 0: zeta, hu, ebar
        self._groups = [("zeta", "hu", "ebar")] + [(f"zeta{i}", f"hu{i}", f"ebar{i}") for i in range(1, modes)]
        self.z = np.zeros(self.filters.size)
        rows = {name: (g.start, g.stop) for name, g in self.filters.group.items()}
        self._rows = np.array([rows[name] for name in kernels().PIECEWISE_GROUPS], dtype=np.int64)
        self._mode_rows = np.array([[rows[name] for name in names] for names in self._groups], dtype=np.int64)
        self._Theta0, self._sigma_m = np.array(self.Theta0), np.array(self.sigma_m)
        self.ms = 0.0
        self._dy_last = None
        self.mode = 0
        self.k = 0

    @property
    def Ds_scale(self) -> float:
        return self._Ds_scale

    @Ds_scale.setter
    def Ds_scale(self, value: float) -> None:
        self._Ds_scale = float(value)
        self.Ds = [d * self._Ds_scale for d in self._Ds_design]

    def set_mode(self, mode: int) -> None:
        """χ: the operating point in effect (0 = the design's, i = the schedule's i-th change)."""
        if not 0 <= mode < len(self.Theta):
            raise ValueError(f"mode {mode}: the law has modes 0..{len(self.Theta) - 1}")
        self.mode = int(mode)

    def _chi(self) -> np.ndarray:
        chi = np.zeros(len(self.Theta))
        chi[self.mode] = 1.0
        return chi

    def step(self, dx: np.ndarray, r: np.ndarray) -> MracStep:
        dx, r = np.asarray(dx, dtype=float), np.asarray(r, dtype=float)
        fl, chi = self.filters, self._chi()
        dy = self.C @ dx
        omega = np.concatenate([fl.output("omega1", self.z), fl.output("omega2", self.z), dy, r, [1.0]])
        du = self.Theta[self.mode].T @ omega                                # (10.3.1)
        v = np.zeros(fl.inputs)
        v[fl.group["omega1"]], v[fl.group["omega2"]] = np.tile(du, self.nu - 1), np.tile(dy, self.nu - 1)
        v[fl.group["ym"]] = r
        for i, (zeta_g, hu_g, _) in enumerate(self._groups):
            v[fl.group[zeta_g]], v[fl.group[hu_g]] = chi[i] * omega, chi[i] * du
        ym = fl.output("ym", self.z)
        e = dy - ym
        modes, p = len(self.Theta), self.Theta[0].shape[0]
        x = kernels().piecewise_pack(self.z, self.Theta, self.Psi, self.theta_lower, self.ms)
        epsilon, m2, *_ = kernels().piecewise_signals(x, e, chi, fl.H, fl.J, self._mode_rows, p, self.M)
        slope = self.dy_slope(dy)
        x = kernels().piecewise_rk4(x, self.period_s, self.substeps, dy, v, chi, du, dy, slope, fl.F, fl.G, fl.H,
                                      fl.J, self._rows, self._mode_rows, p, self.M, self.nu, np.array(self.Ds),
                                      self._Theta0, self._sigma_m, self.sigma0, self.delta0, self.Gamma,
                                      float(self.Gamma_theta), self.adapt)
        self.z, self.Theta, self.Psi, self.theta_lower, self.ms = kernels().piecewise_unpack(x, fl.size, modes, p,
                                                                                              self.M)
        self.k += 1
        return MracStep(du=du, e=e, ym=ym, epsilon=epsilon, m2=m2)

    def reengage(self, output_offset: np.ndarray) -> None:
        super().reengage(output_offset)
        self.ms = 0.0

    def current_parameters(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The mode's own (Θ, Ψ, θ-lower)."""
        return self.Theta[self.mode], self.Psi[self.mode], self.theta_lower[self.mode]
