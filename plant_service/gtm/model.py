"""GTM T2 rigid-body model: mass properties, engines, atmosphere, forces and moments, 6-DOF
equations of motion (AERO_MODEL.md §5, §6, §8, §9). Pure: x, controls in; ẋ out.

State (GTM order) x = [u v w (ft/s), p q r (rad/s), lat lon (rad), h (ft), φ θ ψ (rad)].
Controls: surface deflections [deg] by name (aero.SURFACES) and throttle [%] per engine.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from plant_service.gtm import aero

PARAMS = Path(__file__).resolve().parents[1] / "gtm_data" / "gtm_t2_params.json"
STATE_NAMES = ("u", "v", "w", "p", "q", "r", "lat", "lon", "h", "phi", "theta", "psi")
PARAMETER_SETS = ("v1308", "2009")


@dataclass(frozen=True)
class Atmosphere:
    rho_slugft3: float
    p_psf: float
    a_ftps: float


def atmosphere(h_ft: float, c: dict) -> Atmosphere:
    """1976 standard troposphere (§8): geopotential altitude clamped to 0..11 km."""
    re = c["earth_radius_geopotential_ft"]
    hg = min(max(re * h_ft / (re + h_ft), 0.0), 11000.0 / 0.3048)
    t = 518.67 - 0.0035662 * hg
    p = 2116.22 * (t / 518.67) ** 5.2559
    return Atmosphere(p / (1716.559 * t), p, math.sqrt(1.4 * 1716.559 * t))


def dcm_body_from_ned(phi: float, theta: float, psi: float) -> np.ndarray:
    """3-2-1 direction cosine matrix: v_body = DCM · v_ned."""
    cph, sph, cth, sth, cps, sps = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                                    math.cos(psi), math.sin(psi))
    return np.array([[cth * cps, cth * sps, -sth],
                     [sph * sth * cps - cph * sps, sph * sth * sps + cph * cps, sph * cth],
                     [cph * sth * cps + sph * sps, cph * sth * sps - sph * cps, cph * cth]])


def cross(a, b) -> np.ndarray:
    """a × b for 3-vectors (numpy's general np.cross costs ~25 µs a call; this ~2 µs)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _tensor(ixx, iyy, izz, ixz, iyz, ixy) -> np.ndarray:
    return np.array([[ixx, -ixy, -ixz], [-ixy, iyy, -iyz], [-ixz, -iyz, izz]])


class GTM:
    """The aircraft. `parameter_set` "v1308" (GTM_DesignSim release, default) or "2009" (the older
    AirSTAR T2 mass properties and thrust table that the dissertation's linearization matches)."""

    def __init__(self, parameter_set: str = "v1308", db: aero.AeroDatabase | None = None,
                 aerodynamics: bool = True, thrust: bool = True):
        if parameter_set not in PARAMETER_SETS:
            raise ValueError(f"unknown GTM parameter set {parameter_set!r}; known {PARAMETER_SETS}")
        self.parameter_set = parameter_set
        self.aerodynamics, self.thrust = aerodynamics, thrust    # off: a free rigid body (integrator checks)
        self.params = json.loads(PARAMS.read_text())
        self.db = db or aero.AeroDatabase()
        g = self.params["geometry"]
        self.geo = aero.Geometry(g["S_ft2"], g["cbar_ft"], g["b_ft"])
        self.r_ref = np.array(g["ref_cg_ARS_ft"])
        self.g = self.params["constants"]["g_ftps2"]
        self.earth_radius_ft = self.params["constants"]["earth_radius_eom_ft_derived"]
        e = self.params["engines"]
        legacy = self.params["legacy_2009_T2_mass_properties_validation_only"]
        angles = ((legacy["engl_ang_deg"], legacy["engr_ang_deg"]) if parameter_set == "2009"
                  else (e["left"]["angles_deg"], e["right"]["angles_deg"]))
        self.engine_pos = [np.array(e["left"]["position_ARS_ft"]), np.array(e["right"]["position_ARS_ft"])]
        self.engine_axis = []
        for a in angles:
            a2, a3 = math.radians(a[1]), math.radians(a[2])
            self.engine_axis.append(np.array([math.cos(a2) * math.cos(a3), math.sin(a3), -math.sin(a2) * math.cos(a3)]))
        d, length, rho = e["shaft_diameter_ft_derived"], e["shaft_length_ft_derived"], e["shaft_density_slugft3"]
        self.rotor_inertia = math.pi * d ** 4 / 32 * length * rho
        self._mass_cache: dict[int, tuple] = {}

    # -- mass properties (§5) -------------------------------------------------------------------
    def mass_properties(self, damage_case: int = 0, gear_down: bool = False):
        """(mass slug, CG in ARS ft, inertia tensor slug·ft²) with the GTM_DesignSim CG rule."""
        key = (damage_case, gear_down)
        if key in self._mass_cache:
            return self._mass_cache[key]
        m = self.params["mass"]
        if self.parameter_set == "2009":
            legacy = self.params["legacy_2009_T2_mass_properties_validation_only"]
            w0, inertia0, cg0 = legacy["w0_lbf"], legacy["Inertia0_slugft2_IxxIyyIzzIxzIyzIxy"], self.r_ref
        else:
            w0, inertia0, cg0 = m["w0_lbf"], m["Inertia0_slugft2_IxxIyyIzzIxzIyzIxy"], np.array(m["cg_pos0_ARS_ft"])
        inertia = np.array(inertia0, dtype=float)
        fuel = m["fuel_inertia_poly"]
        inertia[:3] += [fuel["Ixx"][-1], fuel["Iyy"][-1], fuel["Izz"][-1]]   # fuel_used = 0: constants
        weight, d_cg = w0, np.zeros(3)
        if damage_case:
            case = self.params["damage_cases"][damage_case - 1]
            weight += case["dWeight_lbf"]
            d_cg = np.array(case["dCG_ARS_ft"])
            inertia += case["dInertia_slugft2_IxxIyyIzzIxzIyzIxy"]
        cg = w0 * np.asarray(cg0) / weight + d_cg          # as implemented (divides by the damaged W)
        if gear_down:
            cg = cg + m["cg_shift_gear_down_ft"]
            inertia += m["inertia_shift_gear_down_slugft2_IxxIyyIzzIxzIyzIxy"]
        out = (weight / self.g, cg, _tensor(*inertia))
        self._mass_cache[key] = out
        return out

    # -- engines (§6) -----------------------------------------------------------------------------
    def engine_rpm_pct(self, throttle_pct: float) -> float:
        if self.parameter_set == "2009":
            legacy = self.params["legacy_2009_T2_mass_properties_validation_only"]
            return float(np.interp(throttle_pct, legacy["thrust_model_handle_pct"], legacy["thrust_model_rpm_pct"]))
        return float(np.polyval(self.params["engines"]["throttle_to_rpm_pct_poly"], throttle_pct))

    def engine_thrust_lbf(self, rpm_pct: float, atm: Atmosphere, qbar_psf: float) -> float:
        p_ratio = atm.p_psf / self.params["atmosphere"]["p_sl_psf"]
        if self.parameter_set == "2009":
            legacy = self.params["legacy_2009_T2_mass_properties_validation_only"]
            return float(np.interp(rpm_pct, legacy["thrust_model_rpm_pct"], legacy["thrust_model_thrust_lbf"])) * p_ratio
        e = self.params["engines"]
        return max(0.0, float(np.polyval(e["rpm_pct_to_thrust_poly_lbf"], rpm_pct)) * p_ratio
                   - e["ram_drag_coef"] * qbar_psf * self.geo.S_ft2)

    # -- air data (§8) ----------------------------------------------------------------------------
    def air_data(self, x: np.ndarray, wind_body_ftps=(0.0, 0.0, 0.0)):
        ua, va, wa = x[0] - wind_body_ftps[0], x[1] - wind_body_ftps[1], x[2] - wind_body_ftps[2]
        tas = math.sqrt(ua * ua + va * va + wa * wa)
        alpha = math.degrees(math.atan2(wa, ua))
        beta = math.degrees(math.asin(va / tas)) if tas > 0 else 0.0
        atm = atmosphere(x[8], self.params["atmosphere"])
        qbar = 0.5 * atm.rho_slugft3 * tas * tas
        eas = tas * math.sqrt(atm.rho_slugft3 / self.params["atmosphere"]["rho_sl_slugft3"])
        return tas, alpha, beta, qbar, eas, atm

    # -- equations of motion (§9) -------------------------------------------------------------------
    def derivative(self, x: np.ndarray, controls: dict, damage_case: int = 0,
                   surface_gains: dict | None = None, wind_body_ftps=(0.0, 0.0, 0.0)) -> np.ndarray:
        """ẋ for the 12-state rigid body; controls: surfaces [deg], 'throttle_left_pct', 'throttle_right_pct';
        surface_gains: effectiveness per surface (loss-of-effectiveness failures), times the damage gains;
        wind_body_ftps: air velocity over the ground in body axes (steady wind and gusts)."""
        u, v, w, p, q, r, lat, lon, h, phi, theta, psi = x
        gear_down = controls.get("GEAR", 0.0) >= 0.5
        mass, r_cg, inertia = self.mass_properties(damage_case, gear_down)
        tas, alpha, beta, qbar, _eas, atm = self.air_data(x, wind_body_ftps)
        gains = dict(surface_gains or {})
        if damage_case:
            gains.update({k: 0.0 for k in self.params["damage_cases"][damage_case - 1]["surface_gains_zero"]})
        c = (aero.coefficients(self.db, self.geo, alpha, beta, p, q, r, tas, controls, damage_case, gains)
             if self.aerodynamics else np.zeros(6))
        qs = qbar * self.geo.S_ft2
        force = qs * c[[0, 1, 2]]
        moment = qs * np.array([self.geo.b_ft * c[3], self.geo.cbar_ft * c[4], self.geo.b_ft * c[5]])
        moment = moment + cross(self.r_ref - r_cg, force)            # transfer to the CG (§5)
        omega = np.array([p, q, r])
        h_rotor = np.zeros(3)
        for side, pos, axis in (("left", self.engine_pos[0], self.engine_axis[0]),
                                ("right", self.engine_pos[1], self.engine_axis[1])):
            if not self.thrust:
                break
            n_pct = self.engine_rpm_pct(controls.get(f"throttle_{side}_pct", 0.0))
            thrust = self.engine_thrust_lbf(n_pct, atm, qbar) * axis
            force = force + thrust
            moment = moment + cross(pos - r_cg, thrust)
            h_rotor = h_rotor + self.rotor_inertia * (2 * math.pi / 60) * 1230 * n_pct * axis
        moment = moment + cross(omega, h_rotor)                       # sign as GTM_DesignSim (§6)
        dcm = dcm_body_from_ned(phi, theta, psi)
        force = force + dcm @ np.array([0.0, 0.0, mass * self.g])
        vel = np.array([u, v, w])
        v_dot = force / mass - cross(omega, vel)
        omega_dot = np.linalg.solve(inertia, moment - cross(omega, inertia @ omega))
        sph, cph, tth, cth = math.sin(phi), math.cos(phi), math.tan(theta), math.cos(theta)
        euler_dot = [p + tth * (q * sph + r * cph), q * cph - r * sph, (q * sph + r * cph) / cth]
        v_ned = dcm.T @ vel
        rad = self.earth_radius_ft + h
        pos_dot = [v_ned[0] / rad, v_ned[1] / (rad * math.cos(lat)), -v_ned[2]]
        return np.concatenate([v_dot, omega_dot, pos_dot, euler_dot])
