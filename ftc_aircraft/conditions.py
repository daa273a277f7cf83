"""The design conditions of the §7.3 MRAC, checked on a sampled linear model (pure).

For Δx(k+1) = A Δx(k) + B Δu(k) (+ f0), Δy = C Δx with M inputs and M outputs (dissertation §7.1):
    (A1) every transmission zero of C(zI − A)⁻¹B lies inside the unit circle (minimum phase in
         discrete time: the zeros become closed-loop poles under output matching);
    (A2) (A, B) controllable and (A, C) observable (PBH test at each eigenvalue of A);
    (A3) the interactor ξ(z) = diag{z^ρi} with the relative degrees ρi, and Kp (rows ci A^{ρi−1} B)
         nonsingular; the FCC is built for one interactor degree ρ (§7.3 as printed: every ρi = 1,
         so that Kp = CB (7.2.21), Thm 7.2.1; ρ = 2 with a one-sample loop delay in the model), so
         every ρi must equal it;
    (A4) the signs of the leading principal minors Δi of Kp are known: the same for every
         damage case the controller must survive (Ds of (7.3.12) is chosen from them once).

Why not python-control's zeros, ctrb and obsv: they give the same results here (tests/test_conditions.py
pins transmission_zeros, controllable and observable to them on the linear and the realistic GTM
models), but `import control` costs a process 1.4–2.0 s (measured, `python -X importtime`), and
the FCC checks these conditions as it starts. (Without a rudder, python-control 0.10.2 also reports
the model's infinite zero as a NaN among the finite ones; transmission_zeros leaves it out.) The
relative degrees and Kp (A3) have no python-control counterpart.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
from scipy import linalg

from ftc_bus.errors import ConfigError

RANK_TOL = 1e-9          # relative to the largest singular value


class DesignError(ConfigError):
    """A configuration that breaks a condition the §7.3 proofs need; the message names it."""


def relative_degrees(A: np.ndarray, B: np.ndarray, C: np.ndarray, tol: float = 1e-9) -> list[int]:
    """ρi = min{k ≥ 1 : ci A^{k−1} B ≠ 0} with a relative tolerance (docs/theory.md, T1)."""
    n = A.shape[0]
    degrees = []
    norm_a, norm_b = max(float(np.linalg.norm(A, 2)), 1e-300), float(np.linalg.norm(B, 2))
    for ci in C:
        row, power = ci.copy(), 1.0
        for k in range(1, n + 1):
            if np.linalg.norm(row @ B) > tol * np.linalg.norm(ci) * power * norm_b:
                degrees.append(k)
                break
            row, power = row @ A, power * norm_a
        else:
            raise DesignError(f"output row {ci} never sees the input (ci A^k B = 0 for all k < n)")
    return degrees


def high_frequency_gain(A: np.ndarray, B: np.ndarray, C: np.ndarray, degree: int = 1) -> np.ndarray:
    """Kp for the diagonal interactor ξm(z) = diag{z^{ρ−1}(z + ai)} of degree ρ: Kp = C A^{ρ−1} B.
    ρ = 1 is §7.3 as printed (Kp = CB (7.2.21), Thm 7.2.1); ρ = 2 is the same plant seen through a
    one-sample input delay (the delayed command a state of the design model, design.with_input_delay)."""
    degrees = relative_degrees(A, B, C)
    if any(d != degree for d in degrees):
        raise DesignError(f"(A3): the sampled model has relative degrees {degrees}; the FCC's interactor is "
                          f"diag{{z^{degree - 1}(z + ai)}} (all relative degrees {degree})")
    kp = C @ np.linalg.matrix_power(A, degree - 1) @ B
    if abs(np.linalg.det(kp)) < 1e-14 * max(np.abs(kp).max(), 1e-300) ** kp.shape[0]:
        raise DesignError("(A3): Kp = CB is singular")
    return kp


def leading_minor_signs(K: np.ndarray) -> list[int]:
    """sign(Δi), Δi = det K[:i, :i] (A4)."""
    minors = [np.linalg.det(K[:i, :i]) for i in range(1, K.shape[0] + 1)]
    if any(m == 0 for m in minors):
        raise DesignError(f"(A4): a leading principal minor of Kp is zero: {minors}")
    return [int(np.sign(m)) for m in minors]


@dataclass
class Conditions:
    name: str
    zeros: np.ndarray                       # finite transmission zeros (complex)
    controllable: bool
    observable: bool
    relative_degrees: list[int]
    kp: np.ndarray | None                   # None when a relative degree is undefined
    minor_signs: list[int] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)   # each names its condition, "(A1): ..."

    @property
    def max_zero_modulus(self) -> float:
        return float(np.max(np.abs(self.zeros))) if self.zeros.size else 0.0

    @property
    def ok(self) -> bool:
        return not self.problems


def transmission_zeros(A, B, C, D=None) -> np.ndarray:
    """Finite z where [zI − A, −B; C, D] loses rank: the finite generalized eigenvalues of the
    Rosenbrock pencil ([A, B; C, D], [I, 0; 0, 0]) (square systems)."""
    A, B, C = (np.asarray(m, dtype=float) for m in (A, B, C))
    n, m = B.shape
    D = np.zeros((C.shape[0], m)) if D is None else np.asarray(D, dtype=float)
    M = np.block([[A, B], [C, D]])
    N = np.block([[np.eye(n), np.zeros((n, m))], [np.zeros((C.shape[0], n + m))]])
    alpha, beta = linalg.eig(M, N, right=False, homogeneous_eigvals=True)
    finite = np.abs(beta) > 1e-9 * np.maximum(np.abs(alpha), 1.0)
    return np.sort_complex(alpha[finite] / beta[finite])


def _full_rank(M: np.ndarray, rows: int) -> bool:
    s = np.linalg.svd(M, compute_uv=False)
    return bool(s.size >= rows and s[rows - 1] > RANK_TOL * s[0])


def controllable(A, B) -> bool:
    """PBH: rank [λI − A, B] = n at every eigenvalue λ of A."""
    n = A.shape[0]
    return all(_full_rank(np.hstack([lam * np.eye(n) - A, B]), n) for lam in np.linalg.eigvals(A))


def observable(A, C) -> bool:
    return controllable(A.T, C.T)


def output_matrix(spec: str, state_names) -> np.ndarray:
    """C from outputs written as linear combinations of states, one per `;`:
    "theta_rad + 0.5*q_radps; psi_rad + 0.5*r_radps" (§2.1 allows any y = C x); plain decimal
    coefficients."""
    names = list(state_names)
    rows = []
    for output in spec.split(";"):
        row = np.zeros(len(names))
        for term in re.findall(r"[+-]?[^+-]+", output.replace(" ", "")):
            sign = -1.0 if term.startswith("-") else 1.0
            coef, _, name = term.lstrip("+-").rpartition("*")
            if name not in names:
                raise ConfigError(f"output {output.strip()!r}: unknown state {name!r}; known: {names}")
            try:
                row[names.index(name)] += sign * (float(coef) if coef else 1.0)
            except ValueError:
                raise ConfigError(f"output {output.strip()!r}: bad coefficient {coef!r}") from None
        rows.append(row)
    return np.array(rows)


def check(A, B, C, name: str = "model", interactor_degree: int = 1) -> Conditions:
    A, B, C = (np.asarray(m, dtype=float) for m in (A, B, C))
    problems = []
    if B.shape[1] != C.shape[0]:
        problems.append(f"(A3): {B.shape[1]} inputs for {C.shape[0]} outputs: the design needs a square plant")
    zeros = transmission_zeros(A, B, C) if not problems else np.array([])
    outside = zeros[np.abs(zeros) >= 1.0]
    if outside.size:
        problems.append(f"(A1): transmission zeros on or outside the unit circle: "
                        f"{', '.join(f'{z:.4g}' for z in outside)}")
    ctrb, obsv = controllable(A, B), observable(A, C)
    if not ctrb:
        problems.append("(A2): (A, B) is not controllable")
    if not obsv:
        problems.append("(A2): (A, C) is not observable")
    degrees, kp, signs = [], None, []
    try:
        degrees = relative_degrees(A, B, C)
        kp = np.array([C[i] @ np.linalg.matrix_power(A, d - 1) @ B for i, d in enumerate(degrees)])
        if any(d != interactor_degree for d in degrees):
            problems.append(f"(A3): relative degrees {degrees}, the FCC's interactor is diag{{z^{interactor_degree}}}")
        if abs(np.linalg.det(kp)) < 1e-14 * max(np.abs(kp).max(), 1e-300) ** kp.shape[0]:
            problems.append("(A3): Kp is singular")
        else:
            signs = leading_minor_signs(kp)   # (A4)
    except DesignError as exc:
        problems.append(str(exc))
    return Conditions(name, zeros, ctrb, obsv, degrees, kp, signs, problems)


def check_cases(models: dict[str, tuple], interactor_degree: int = 1) -> tuple[list[Conditions], list[str]]:
    """Each (A, B, C) checked, and (A4) across them: the minor signs must agree with the first
    (nominal) model's. Returns the reports and the cross-case problems."""
    reports = [check(A, B, C, name=name, interactor_degree=interactor_degree) for name, (A, B, C) in models.items()]
    nominal = reports[0].minor_signs
    disagree = [r.name for r in reports[1:] if r.minor_signs and r.minor_signs != nominal]
    problems = [f"(A4): signs of the leading principal minors of Kp differ from the nominal {nominal} in: "
                f"{', '.join(disagree)}"] if disagree else []
    return reports, problems


def require(A, B, C, interactor_degree: int = 1) -> None:
    """Raise DesignError naming the first condition that fails (the FCC refuses to start)."""
    report = check(A, B, C, "nominal", interactor_degree)
    if report.problems:
        raise DesignError(report.problems[0])


def table(reports: list[Conditions]) -> str:
    """Markdown table: one row per model."""
    rows = ["| model | max abs zero (A1) | zeros outside | ctrb / obsv (A2) | rel. degrees (A3) | Kp "
            "| minor signs (A4) | ok |",
            "|---|---|---|---|---|---|---|---|"]
    for r in reports:
        kp = "–" if r.kp is None else "[" + "; ".join(" ".join(f"{v:.4g}" for v in row) for row in r.kp) + "]"
        rows.append(f"| {r.name} | {r.max_zero_modulus:.4f} | {int(np.sum(np.abs(r.zeros) >= 1))} "
                    f"| {'yes' if r.controllable else 'NO'} / {'yes' if r.observable else 'NO'} "
                    f"| {r.relative_degrees} | {kp} | {r.minor_signs} | {'yes' if r.ok else 'NO'} |")
    return "\n".join(rows)
