"""Wings-level trim and linearization of the GTM (AERO_MODEL.md §10; dissertation §2.2, §7.1–7.2).

Trim: β = 0, p = q = r = 0, given EAS, altitude and flight-path angle γ; free: α, θ, φ, elevator
(all four segments), aileron (AILL = −δa, AILR = +δa), rudder (both segments) and throttle (both
engines); d/dt(u v w p q r) = 0 and γ met. Actuators, delays and the engine lag are bypassed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ftc_aircraft.servos import grouped_controls
from ftc_bus.errors import ConfigError
from plant_service.gtm.model import GTM, atmosphere, dcm_body_from_ned

KTS_TO_FTPS = 1.687800745


class TrimError(ConfigError):
    pass


@dataclass(frozen=True)
class TrimPoint:
    x: np.ndarray                 # 12 states, GTM order
    elevator_deg: float
    aileron_deg: float
    rudder_deg: float
    throttle_pct: float
    alpha_deg: float
    residual: float               # max |d/dt(u v w p q r)| at the solution


def trim(model: GTM, eas_kts: float, altitude_ft: float = 800.0, gamma_deg: float = 0.0,
         psi_rad: float = math.pi / 2) -> TrimPoint:
    atm = atmosphere(altitude_ft, model.params["atmosphere"])
    tas = eas_kts * KTS_TO_FTPS / math.sqrt(atm.rho_slugft3 / model.params["atmosphere"]["rho_sl_slugft3"])
    gamma = math.radians(gamma_deg)

    def state(z):
        alpha, theta, phi = math.radians(z[0]), z[1], z[2]
        return np.array([tas * math.cos(alpha), 0.0, tas * math.sin(alpha), 0, 0, 0, 0, 0, altitude_ft,
                         phi, theta, psi_rad])

    def residual(z):
        x = state(z)
        f = model.derivative(x, grouped_controls(z[3], z[4], z[5], z[6]))
        v_ned = dcm_body_from_ned(x[9], x[10], x[11]).T @ x[:3]
        flight_path = math.atan2(-v_ned[2], math.hypot(v_ned[0], v_ned[1]))
        # accelerations in ft/s² and rad/s²; γ error scaled to comparable size
        return np.concatenate([f[:6], [10.0 * (flight_path - gamma)]])

    z0 = np.array([3.0, math.radians(3.0) + gamma, 0.0, 0.0, 0.0, 0.0, 40.0])
    lower = [-5.0, -0.5, -0.5, -30.0, -20.0, -30.0, 0.0]
    upper = [20.0, 0.8, 0.5, 20.0, 20.0, 30.0, 100.0]
    from scipy.optimize import least_squares      # here: scipy.optimize costs every process 0.5 s to import
    sol = least_squares(residual, z0, bounds=(lower, upper), xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    worst = float(np.abs(residual(sol.x)).max())
    if worst > 1e-6:
        raise TrimError(f"no wings-level trim at {eas_kts} kt EAS, {altitude_ft} ft, γ = {gamma_deg}°: "
                        f"residual {worst:.3g} (limits or stall reached: α {sol.x[0]:.1f}°, "
                        f"elevator {sol.x[3]:.1f}°, throttle {sol.x[6]:.0f} %)")
    return TrimPoint(state(sol.x), sol.x[3], sol.x[4], sol.x[5], sol.x[6], sol.x[0], worst)


LINMODEL_SETTLE_S = 0.1          # linmodel.m's run before it linearizes (AERO_MODEL.md §10)
LINMODEL_STEP_S = 1e-3           # RK4 step of that run: 1e-4 s gives the same Jacobians to 1e-9


def settle(model: GTM, x: np.ndarray, controls: dict, damage_case: int = 0,
           duration_s: float = LINMODEL_SETTLE_S, step_s: float = LINMODEL_STEP_S) -> np.ndarray:
    """The state after GTM_DesignSim's linmodel settling run: the rigid body flown from x for
    duration_s with the surfaces and throttles held (actuators, delays and engine lag bypassed, as
    in trim) and the damage active from t = 0, by RK4. The dissertation's printed (A2, B2) of the
    25 % wing-tip loss (4.4.1) are the Jacobians at this state, and its "f0" is x − settle(x)."""
    def f(state):
        return model.derivative(state, controls, damage_case)

    x = np.array(x, dtype=float)
    for _ in range(max(1, int(round(duration_s / step_s)))):
        k1 = f(x)
        k2 = f(x + step_s / 2 * k1)
        k3 = f(x + step_s / 2 * k2)
        k4 = f(x + step_s * k3)
        x = x + step_s / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def jacobians(model: GTM, x: np.ndarray, controls: dict, inputs: dict[str, dict], damage_case: int = 0,
              step: float = 1e-5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous (A, B, f0 = f(x0, u0)) by central differences; `inputs` maps an input name to the
    surface increments one unit of it makes (e.g. elevator: all four segments by 1 deg)."""
    f0 = model.derivative(x, controls, damage_case)
    n = len(x)
    A = np.zeros((n, n))
    for j in range(n):
        dx = np.zeros(n)
        dx[j] = step * max(1.0, abs(x[j]))
        A[:, j] = (model.derivative(x + dx, controls, damage_case)
                   - model.derivative(x - dx, controls, damage_case)) / (2 * dx[j])
    B = np.zeros((n, len(inputs)))
    for j, increments in enumerate(inputs.values()):
        plus = {k: controls.get(k, 0.0) + step * increments.get(k, 0.0) for k in set(controls) | set(increments)}
        minus = {k: controls.get(k, 0.0) - step * increments.get(k, 0.0) for k in set(controls) | set(increments)}
        B[:, j] = (model.derivative(x, plus, damage_case) - model.derivative(x, minus, damage_case)) / (2 * step)
    return A, B, f0
