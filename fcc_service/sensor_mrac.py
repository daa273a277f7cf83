"""Adaptive sensor-uncertainty compensation, dissertation chapter 6 (pure core).

Plant ẋ = A x + B u, y = C x (6.1.1), A, B unknown; the outputs are measured states (§6.3: y = [vb, φ]).
Each state sensor reads z_xi = k_xi x_i + Σj b_xij f_xij(t) (6.1.4): an unknown gain k_xi > 0 and
unknown weights b_xij on known signals f_xij (here "1" for a bias, "sin:W" / "cos:W" for sin(W t)).
The sensor inverse x_i = θ*_xiᵀ ψ_xi, ψ_xi = [z_xi, f_xi1, …]ᵀ (6.2.1)-(6.2.2) is folded into the gain:

    u      = Kxᵀ ψx + K2 r,   ω = [ψxᵀ, rᵀ]ᵀ,  Θᵀ = [Kxᵀ, K2]                    (6.2.7)
    ŷi     = θyiᵀ ψyi  (ψyi = ψx of the state that yi is)                      (6.2.12)-(6.2.13)
    ê      = ŷ − ym,  ẽ = ξm(s) h(s)[ê]                                        (6.2.14), (6.2.16)
    ξ      = Θᵀ ζ − h(s)[u],  ζ = h(s)[ω]                                      (6.2.18)-(6.2.19)
    ξyi    = θyiᵀ ζyi − hξii(s)[ŷi],  ζyi = hξii(s)[ψyi]                       (6.2.20)-(6.2.21)
    ε̃      = ẽ + Ψ ξ + [ξy1, …, ξyM]ᵀ                                          (6.2.17)
    Ψ̇      = −Γ ε̃ ξᵀ / m²                                                       (6.2.23)
    Θ̇ᵀ     = −Sp ε̃ ζᵀ / m²                                                      (6.2.24)
    θ̇yi    = −Γyi ε̃i ζyi / m², first entry projected onto θkyi ≥ θ⁰kyi            (6.2.25)
    m²     = 1 + ξᵀξ + ζᵀζ + Σ ζyiᵀ ζyi                                          (6.2.26)

ξm(s) = diag{(s + ai)^ρi} is diagonal here, so hξij = 0 for j ≠ i and the sums over j in (6.2.17),
(6.2.25) and (6.2.26) keep only j = i. Ψ estimates Kp itself (Ψ* = Kp, not an LDS factor: Remark 6.2.3).
(A3) asks for a known Sp with Γp = Kpᵀ Sp⁻¹ = Γpᵀ > 0; the design takes Sp = Λs Kp0ᵀ from the
design model's Kp0, which gives Γp = Λs⁻¹ when Kp = Kp0 and is what (6.3.5) is (Λs = diag{5, 10}).

What the theory promises (Thm 6.2.1): bounded signals and ŷ − ym → 0. The true y − ym is not
claimed to converge (the text: "converges to small values"); tests/test_sensor_mrac.py measures it.

Digital implementation as fcc_service.ct_mrac: u(k) = Θᵀ(kT) ω(k) is sent, then the filters,
reference model and laws are integrated over the sample by RK4 with ψx, ψy, r and u held (the known
signals f(t) too, at t = kT); the projection is applied to the derivative inside the step and the
result clipped to θ⁰ after it (the sampled form of "θkyi never leaves [θ⁰, ∞)").
The controller starts from the nominal matching gains for ideal sensors (unit gains, no bias:
Kx(0) = fraction × K1*ᵀ on the z columns, 0 on the known-signal columns), Ψ(0) = fraction × Kp0 and
θyi(0) = [θky(0), 0, …]: it is not told the sensor faults (the text is silent on these values
except θky(0) = 1.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fcc_service import ct_mrac, design, filter_bank, kernels
from fcc_service.law import ContinuousTimeLaw, MracStep


@dataclass(frozen=True)
class SensorMracConfig:
    """Tunables ([fcc.sensor]); defaults are §6.3's values."""

    a: tuple[float, ...] = (1.0, 1.0)          # ξm,i(s) = (s + ai)^ρi
    h_pole: float = 1.0                        # h(s) = 1/(s + λ)^ρ̄ (§6.3: 1/(s + 1)²)
    sp_scale: tuple[float, ...] = (5.0, 10.0)  # Sp = diag(sp_scale) Kp0ᵀ, so Γp = diag(1/sp_scale) (6.3.5)
    Gamma: float = 1.0                         # Γ = Gamma · I
    Gamma_y: float = 1.0                       # Γyi = Gamma_y · I
    theta_ky0: float = 1.2                     # θkyi(0), the output-sensor inverse gains' start
    theta_ky_lower: float = 1.0                # θ⁰kyi: projection bound, 0 < θ⁰ ≤ 1/k_yi assumed
    init_fraction: float = 0.8                 # Kx(0), K2(0), Ψ(0) = this × nominal
    # the known signals f_xij of (6.1.4), "state:signal" with signal "1", "sin:W" or "cos:W" (W rad/s),
    # e.g. ("v_b_ftps:1", "phi_rad:sin:0.03") for (6.3.2); a state not named has none (z = k x)
    known_signals: tuple[str, ...] = ()
    adapt: bool = True
    substeps: int = 1                          # RK4 steps per sample period


@dataclass(frozen=True)
class KnownSignal:
    """f(t) of a sensor model (6.1.4): 1, sin(W t) or cos(W t), W in rad/s (a plain object, so that
    the FCC's checkpoint can pickle the law)."""

    kind: str                                  # "1", "sin", "cos"
    omega_radps: float = 0.0

    def __call__(self, t_s: float) -> float:
        if self.kind == "1":
            return 1.0
        return float(np.sin(self.omega_radps * t_s) if self.kind == "sin" else np.cos(self.omega_radps * t_s))


def known_signal(name: str) -> KnownSignal:
    """The known signal named "1", "sin:W" or "cos:W"."""
    if name == "1":
        return KnownSignal("1")
    kind, _, w = name.partition(":")
    try:
        omega = float(w)
    except ValueError:
        omega = None
    if kind in ("sin", "cos") and omega is not None and np.isfinite(omega):
        return KnownSignal(kind, omega)
    raise design.DesignError(f"sensor law: unknown known-signal {name!r} (expected '1', 'sin:W' or 'cos:W')")


def known_signals(specs, state_names) -> list[list]:
    """Per state, the functions f_xij(t) of its sensor model from "state:signal" specs."""
    names = list(state_names)
    basis: list[list] = [[] for _ in names]
    for spec in specs:
        state, _, signal = str(spec).partition(":")
        if state not in names:
            raise design.DesignError(f"sensor law: known signal {spec!r}: unknown state {state!r}; known: {names}")
        basis[names.index(state)].append(known_signal(signal))
    return basis


def output_states(C) -> list[int]:
    """The state each output is; DesignError unless every row of C selects one state (§6.3)."""
    C = np.asarray(C, dtype=float)
    states = []
    for i, row in enumerate(C):
        nonzero = np.flatnonzero(row)
        if nonzero.size != 1 or row[nonzero[0]] != 1.0:
            raise design.DesignError(f"sensor law: output {i + 1} is not a measured state (chapter 6 compensates "
                                     f"the output sensors as state sensors, (6.3.3)); C row {row.tolist()}")
        states.append(int(nonzero[0]))
    return states


class SensorCompensatingMRAC(ContinuousTimeLaw):
    """Same interface as mrac.DiscreteMRAC: step(Δz, r) → MracStep (its e is ê = ŷ − ym, the error
    the law knows; the true error needs the true state), reengage, parameter_norms."""

    ADAPTATION_GAIN = "Sp"                     # what the operator's FTC_GAMMA_SCL scales (Γp → Γp / scale)

    def __init__(self, A, B, C, period_s: float, state_names: tuple[str, ...], config: SensorMracConfig | None = None):
        """state_names: the names config.known_signals uses, one per state."""
        cfg = config or SensorMracConfig()
        A, B, C = (np.asarray(m, dtype=float) for m in (A, B, C))
        self.n, self.M, self.period_s = A.shape[0], C.shape[0], float(period_s)
        self.outputs = output_states(C)
        report = ct_mrac.check(A, B, C, "nominal", ct_mrac.far_zero_radps(period_s))
        if report.problems:
            raise design.DesignError(report.problems[0])
        self.a, sp_scale = np.asarray(cfg.a, dtype=float), np.asarray(cfg.sp_scale, dtype=float)
        if self.a.shape != (self.M,) or np.any(self.a <= 0) or sp_scale.shape != (self.M,) or np.any(sp_scale <= 0):
            raise design.DesignError(f"sensor law: a and sp_scale need {self.M} positive values each, "
                                     f"got {cfg.a}, {cfg.sp_scale}")
        if not (cfg.h_pole > 0 and cfg.Gamma > 0 and cfg.Gamma_y > 0 and 0 < cfg.theta_ky_lower <= cfg.theta_ky0
                and cfg.substeps >= 1):
            raise design.DesignError("sensor law: h_pole, Gamma, Gamma_y must be > 0, 0 < theta_ky_lower <= "
                                     "theta_ky0, substeps >= 1")
        if len(state_names) != self.n:
            raise design.DesignError(f"sensor law: {len(state_names)} state names for {self.n} states")
        self.basis = known_signals(cfg.known_signals, state_names)
        self.degrees = report.relative_degrees
        nominal = ct_mrac.matching_gains(A, B, C, self.a, self.degrees, np.eye(self.M))
        self.kp = nominal.kp
        self.Sp = np.diag(sp_scale) @ self.kp.T                       # (A3): Γp = Kp0ᵀ Sp⁻¹ = diag(1/sp_scale)
        self.Sp_design = self.Sp.copy()
        gamma_p = self.kp.T @ np.linalg.inv(self.Sp)
        if not (np.allclose(gamma_p, gamma_p.T) and np.all(np.linalg.eigvalsh(0.5 * (gamma_p + gamma_p.T)) > 0)):
            raise design.DesignError("(A3): Kp0ᵀ Sp⁻¹ is not symmetric positive definite")
        # ψx = [z1, f11, …, z2, f21, …]: where each state's reading sits, and each state's block
        sizes = [1 + len(b) for b in self.basis]
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int)
        self._blocks = [np.arange(s, s + size) for s, size in zip(starts, sizes)]
        self.dim_psi = int(sum(sizes))
        K1T, K2 = nominal.theta[:self.n].T, nominal.theta[self.n:self.n + self.M].T
        Kx = np.zeros((self.M, self.dim_psi))
        Kx[:, starts] = K1T                                           # ideal sensors: x = z
        f = cfg.init_fraction
        self.Theta = f * np.hstack([Kx, K2]).T                       # (dim ψx + M) × M
        self.Psi = f * self.kp
        self.theta_y = [np.concatenate([[cfg.theta_ky0], np.zeros(sizes[s] - 1)]) for s in self.outputs]
        self.theta_ky_lower = float(cfg.theta_ky_lower)
        self.Gamma, self.Gamma_y = cfg.Gamma * np.eye(self.M), float(cfg.Gamma_y)
        self.adapt, self.substeps = bool(cfg.adapt), int(cfg.substeps)
        self._y_sizes = [sizes[s] for s in self.outputs]
        h = ([1.0], filter_bank.repeated_pole(cfg.h_pole, max(self.degrees)))
        xi_m = [filter_bank.repeated_pole(ai, d) for ai, d in zip(self.a, self.degrees)]
        xi_m_h = [(x, h[1]) for x in xi_m]
        self.filters = filter_bank.FilterBank([
            ("zeta", [h] * (self.dim_psi + self.M)), ("hu", [h] * self.M), ("etilde", xi_m_h),
            ("ym", [([1.0], x) for x in xi_m]),
            ("zeta_y", [tf for tf, size in zip(xi_m_h, self._y_sizes) for _ in range(size)]),
            ("h_yhat", xi_m_h)])
        self.z = np.zeros(self.filters.size)
        self._groups = np.array([(self.filters.group[g].start, self.filters.group[g].stop)
                                 for g in kernels().SENSOR_GROUPS], dtype=np.int64)
        self._y_starts = np.concatenate([[0], np.cumsum(self._y_sizes)]).astype(np.int64)
        self.k = 0

    def regressor(self, dz: np.ndarray, t_s: float) -> np.ndarray:
        """ψx (6.2.2): each state's reading followed by its known signals at t_s."""
        return np.concatenate([[dz[i], *(f(t_s) for f in fs)] for i, fs in enumerate(self.basis)])

    def step(self, dz: np.ndarray, r: np.ndarray) -> MracStep:
        """Sample k: the sensors' Δz(k) and r(k) in; u(k) = Θᵀ(kT) ω(k) out; the ODEs to (k+1)T."""
        dz, r = np.asarray(dz, dtype=float), np.asarray(r, dtype=float)
        psi_x = self.regressor(dz, self.k * self.period_s)
        psi_y = np.concatenate([psi_x[self._blocks[s]] for s in self.outputs])     # the outputs' ψyi end to end
        omega = np.concatenate([psi_x, r])
        u = self.Theta.T @ omega                                               # (6.2.7)
        fl = self.filters
        v = np.zeros(fl.inputs)
        v[fl.group["zeta"]], v[fl.group["hu"]], v[fl.group["ym"]] = omega, u, r
        v[fl.group["zeta_y"]] = psi_y
        q = self.Theta.shape[0]
        x = kernels().sensor_pack(self.z, self.Theta, self.Psi, self.theta_y)
        epsilon, m2, _, _, _, ehat, _, ym = kernels().sensor_signals(x, psi_y, fl.H, fl.J, self._groups, q, self.M,
                                                                  self._y_starts)
        x = kernels().sensor_rk4(x, self.period_s, self.substeps, v, psi_y, fl.F, fl.G, fl.H, fl.J, self._groups, q,
                              self.M, self._y_starts, self.Gamma, np.ascontiguousarray(self.Sp, dtype=float),
                              self.Gamma_y, self.theta_ky_lower, self.adapt)
        self.z, self.Theta, self.Psi, theta_y = kernels().sensor_unpack(x, fl.size, q, self.M, self._y_starts)
        for th in theta_y:
            th[0] = max(th[0], self.theta_ky_lower)
        self.theta_y = theta_y
        self.k += 1
        return MracStep(du=u, e=ehat, ym=ym, epsilon=epsilon, m2=m2)

    def output_sensor_gains(self) -> np.ndarray:
        """The identified output-sensor gains k̂yi = 1/θkyi (θ*kyi = 1/kyi, (6.2.10))."""
        return np.array([1.0 / th[0] for th in self.theta_y])

    def parameter_norms(self) -> dict:
        """θ2's place holds the output-sensor estimates θy: chapter 6 has no LDS factor θ2…θM."""
        return {"theta_norm": float(np.linalg.norm(self.Theta)), "psi_norm": float(np.linalg.norm(self.Psi)),
                "theta2_norm": float(np.linalg.norm(np.concatenate(self.theta_y)))}
