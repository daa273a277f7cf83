"""Linearized GTM at 90 knots EAS, wings level, from dissertation §4.4.1, (4.4.1).

Continuous-time perturbation model about the operating point (x0, u0):

    d/dt Δx = A Δx + B Δu + f0,      Δx = x − x0,  Δu = u − u0

state  x = [u_b ft/s, w_b ft/s, q_b rad/s, θ rad, v_b ft/s, r_b rad/s, p_b rad/s, φ rad, ψ rad]
input  u = [elevator deg, rudder deg]

(A1, B1, f0 = 0) is the healthy aircraft, (A2, B2, f0) the aircraft that lost its left wing tip.
Units are not printed in the text (docs/theory.md, T11); they follow from the entries (g = 32.1
in the θ column, 146 ≈ u_b0 in the q column) and surface deflections are taken in deg. The damaged
model's kinematic rows do not match a zero-rate operating point (docs/theory.md, "Readings chosen"):
it is used as given.

The model is integrated exactly over each sample with the input held (zero-order hold): the
augmented matrix exponential gives Ad = e^{AT}, Bd = ∫0^T e^{Aτ}dτ B, fd = ∫0^T e^{Aτ}dτ f0.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ftc_aircraft import air_data
from ftc_bus.errors import ConfigError
from ftc_bus.messages import body_to_ned
from plant_service.sampling import zoh

STATE_NAMES = ("u_b_ftps", "w_b_ftps", "q_radps", "theta_rad", "v_b_ftps", "r_radps", "p_radps",
               "phi_rad", "psi_rad")
INPUT_NAMES = ("elevator_deg", "rudder_deg")

A1 = np.array([
    [-0.0380, 0.2807, -7.4780, -32.10, -0.0037, -0.0005, 0, 0, 0],
    [-0.2460, -3.4110, 146.2, -2.1750, 0.0004, 0, 0.0005, -0.0069, 0],
    [0.0130, -0.3579, -4.4020, 0, 0.0085, 0.0377, -0.0016, 0, 0],
    [0, 0, 1, 0, 0, -0.0002, 0, 0.0002, 0],
    [-0.0004, 0.0017, 0, -0.0005, -0.6868, -151.5, 7.9150, 32.10, 0],
    [0, -0.0009, -0.0293, 0, 0.2735, -1.6850, -0.2679, 0, 0],
    [0, -0.0001, 0.0020, 0, -0.7289, 1.8910, -6.7690, 0, 0],
    [0, 0, 0, -0.0002, 0, 0.0678, 1, 0, 0],
    [0, 0, 0.0002, 0, 0, 1.0020, 0, 0.0002, 0]])
A2 = np.array([
    [-0.0361, 0.1460, -8.3640, -32.09, 0.0099, -0.2118, 0, 0, 0],
    [-0.1531, -3.1150, 146, -2.337, 0.5486, 0, 0.2118, 0.7877, 0],
    [0.0162, -0.1789, -4.2230, 0, -0.0046, -0.4568, 0.1079, 0, 0],
    [0, 0, 0.9997, 0, 0, 0.0245, 0, 0.0082, 0],
    [0.0050, -0.5134, 0, 0.0574, -0.6777, -151.4, 8.86, 32.08, 0],
    [0.0003, -0.0438, 0.2999, 0, 0.2803, -1.7270, -0.3438, 0, 0],
    [-0.0201, -0.8670, 0.7788, 0, -0.8383, 2.3290, -6.1570, 0, 0],
    [0, 0, -0.0018, -0.0083, 0, 0.0728, 1, 0.0070, 0],
    [0, 0, -0.0246, -0.0006, 0, 1.002, 0, 0.0962, 0]])
B1 = np.array([[-0.0011, -0.0098], [-0.8699, -0.1217], [-1.0860, 0], [0, 0], [0, 0.6157],
               [0, -0.5951], [0, 0.3826], [0, 0], [0, 0]])
B2 = np.array([[0.0007, -0.0086], [-0.8875, -0.1349], [-1.0690, -0.0015], [0, 0], [0, 0.6269],
               [0.0056, -0.6114], [0.1264, 0.4697], [0, 0], [0, 0]])
F0_DAMAGED = np.array([0.04, -0.93, -0.09, 0, 0.21, 0, 0.48, 0.02, 0])

# Operating point. u_b0, w_b0, θ0 are read off the matrices (0-based indices): A1[4,5] = −u_b0
# (v̇ ∝ −u r), A1[4,6] = w_b0 (v̇ ∝ w p), A1[7,5] = tan θ0, A1[8,5] = 1/cos θ0. The trim surfaces u0 are not
# printed in the text; 0 deg is used (the model is in perturbations, u0 only offsets readouts).
X0 = np.array([151.5, 7.915, 0.0, float(np.arctan(0.0678)), 0.0, 0.0, 0.0, 0.0, 0.0])
U0 = np.array([0.0, 0.0])
AIRSPEED_KTS_EAS = 90.0
OUTPUT_MATRIX = np.zeros((2, 9))
OUTPUT_MATRIX[0, 3] = 1.0  # θ
OUTPUT_MATRIX[1, 8] = 1.0  # ψ
OUTPUT_NAMES = ("theta_rad", "psi_rad")

HEALTHY = 0
WING_TIP_DAMAGE = 1
DAMAGE_CASES = {WING_TIP_DAMAGE: "left wing tip lost (dissertation §4.4.1)"}


@dataclass(frozen=True)
class ContinuousModel:
    A: np.ndarray
    B: np.ndarray
    f0: np.ndarray


def continuous(damage_case: int) -> ContinuousModel:
    if damage_case == HEALTHY:
        return ContinuousModel(A1, B1, np.zeros(9))
    if damage_case == WING_TIP_DAMAGE:
        return ContinuousModel(A2, B2, F0_DAMAGED)
    raise ConfigError(f"linear GTM has no damage case {damage_case}; known: {sorted(DAMAGE_CASES)}")


@lru_cache(maxsize=16)
def discrete(damage_case: int, period_s: float) -> ContinuousModel:
    """Exact zero-order-hold sampling of the continuous model, f0 treated as a held input."""
    c = continuous(damage_case)
    m = c.B.shape[1]
    ad, bd = zoh(c.A, np.column_stack([c.B, c.f0]), period_s)
    return ContinuousModel(ad, bd[:, :m], bd[:, m])


def _ned_velocity(x: np.ndarray) -> np.ndarray:
    # x in STATE_NAMES order: u=0, w=1, θ=3, v=4, φ=7, ψ=8
    return body_to_ned(x[7], x[3], x[8], (x[0], x[4], x[1]))


class LinearGTM:
    """The swappable aircraft model: step one sample with the input held (ZOH)."""

    name = "linear-gtm-90kt"
    state_names = STATE_NAMES
    input_names = INPUT_NAMES
    damage_cases = DAMAGE_CASES
    actuator_names: tuple[str, ...] = ()

    def __init__(self, period_s: float):
        if not period_s > 0:
            raise ConfigError(f"sample period must be > 0 s, got {period_s}")
        self.period_s = float(period_s)
        self.u_trim = U0.copy()

    def initial_state(self) -> np.ndarray:
        """The 9 states of (4.4.1) followed by a display-only NED position [ft]."""
        return np.concatenate([X0, np.zeros(3)])

    def step(self, x: np.ndarray, u: np.ndarray, faults) -> np.ndarray:
        """x((k+1)T) from x(kT) and u held over [kT, (k+1)T) (absolute values); of the active
        faults this model applies the damage case only (actuator_names is empty)."""
        d = discrete(faults.damage_case, self.period_s)
        # Δx(k+1) = Ad Δx(k) + Bd Δu(k) + fd
        nxt = X0 + d.A @ (x[:9] - X0) + d.B @ (u - U0) + d.f0
        # position (not part of the linear model): NED velocity at both ends, trapezoidal
        position = x[9:] + 0.5 * (_ned_velocity(x) + _ned_velocity(nxt)) * self.period_s
        return np.concatenate([nxt, position])

    def validity(self, x: np.ndarray) -> str | None:
        """A linear model is valid nowhere in particular; only a non-finite state is reported."""
        return None if np.all(np.isfinite(x)) else "diverged: non-finite state"

    def sensors(self, x: np.ndarray) -> dict:
        """What the sensors report (PlantState fields), ideal sensors."""
        north, east, down = x[9:12]
        tas, alpha, beta = air_data.vane_angles(float(x[0]), float(x[4]), float(x[1]))    # still air
        return dict(zip(STATE_NAMES, map(float, x[:9])), north_ft=north, east_ft=east, down_ft=down,
                    airspeed_ftps=tas, altitude_ft=-down, alpha_rad=alpha, beta_rad=beta)

    def operating_point(self) -> dict:
        """The hand-over to the flight side: x0, u0, outputs, and the nominal sampled model."""
        d = discrete(HEALTHY, self.period_s)
        return {
            "model": self.name,
            "period_s": self.period_s,
            "airspeed_kts_eas": AIRSPEED_KTS_EAS,
            "state_names": list(STATE_NAMES),
            "x0": X0.tolist(),
            "input_names": list(INPUT_NAMES),
            "u0": U0.tolist(),
            "output_names": list(OUTPUT_NAMES),
            "C": OUTPUT_MATRIX.tolist(),
            "A": d.A.tolist(),
            "B": d.B.tolist(),
            "B_by_input": {name: d.B[:, j].tolist() for j, name in enumerate(INPUT_NAMES)},
            "source": "dissertation (4.4.1), healthy (A1, B1), ZOH-sampled at period_s",
            "damage_models": [self._damage_model(case) for case in sorted(DAMAGE_CASES)],
        }

    def _damage_model(self, case: int) -> dict:
        """The damaged model (A2, B2, f0) of (4.4.1), ZOH-sampled (operating_point.DamageModel)."""
        d = discrete(case, self.period_s)
        return {"case": case, "name": DAMAGE_CASES[case], "A": d.A.tolist(),
                "B_by_input": {name: d.B[:, j].tolist() for j, name in enumerate(INPUT_NAMES)}, "f": d.f0.tolist()}
