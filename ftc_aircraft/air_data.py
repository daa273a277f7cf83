"""Air data: what the pitot tube and the angle-of-attack and sideslip vanes measure, and the body
wind it gives with the inertial velocity (the GTM's AirData sensors: gtm_t2_params.json's
sensor_noise alpha_deg, beta_deg, KTAS_kt).

Body axes x forward, y right, z down; velocities in ft/s, angles in rad.
"""

from __future__ import annotations

import math

import numpy as np

# the body wind's components as a sampled model's inputs (operating point B_by_input columns
# ∂x(k+1)/∂w, w held over the sample): a disturbance the air data measure, not a command
WIND_INPUTS = ("wind_u_ftps", "wind_v_ftps", "wind_w_ftps")


def vane_angles(u_air_ftps: float, v_air_ftps: float, w_air_ftps: float) -> tuple[float, float, float]:
    """(true airspeed [ft/s], α, β [rad]) of the air-relative body velocity: α = atan2(w, u),
    β = asin(v / V) (AERO_MODEL.md §8); β = 0 at rest."""
    tas = math.sqrt(u_air_ftps ** 2 + v_air_ftps ** 2 + w_air_ftps ** 2)
    beta = math.asin(max(-1.0, min(1.0, v_air_ftps / tas))) if tas > 0 else 0.0
    return tas, math.atan2(w_air_ftps, u_air_ftps), beta


def body_wind_ftps(u_b_ftps: float, v_b_ftps: float, w_b_ftps: float, airspeed_ftps: float,
                   alpha_rad: float, beta_rad: float) -> np.ndarray:
    """The wind in body axes [ft/s]: the inertial body velocity less the air-relative one that the
    airspeed and the vanes give, V (cos α cos β, sin β, sin α cos β)."""
    ca, sa, cb, sb = math.cos(alpha_rad), math.sin(alpha_rad), math.cos(beta_rad), math.sin(beta_rad)
    return np.array([u_b_ftps - airspeed_ftps * ca * cb, v_b_ftps - airspeed_ftps * sb,
                     w_b_ftps - airspeed_ftps * sa * cb])


def measured_wind_ftps(state) -> np.ndarray:
    """The body wind of one sample's sensors (a PlantState: u_b, v_b, w_b, airspeed, α, β)."""
    return body_wind_ftps(state.u_b_ftps, state.v_b_ftps, state.w_b_ftps, state.airspeed_ftps,
                          state.alpha_rad, state.beta_rad)


def interval_wind_ftps(before, after) -> np.ndarray:
    """The body wind over the sample interval between two samples' sensors: the mean of the two
    estimates (each end's vane noise halved in variance)."""
    return 0.5 * (measured_wind_ftps(before) + measured_wind_ftps(after))
