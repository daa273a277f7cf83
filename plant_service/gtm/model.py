"""GTM T2 rigid-body model: mass properties, engines, atmosphere, forces and moments, 6-DOF
equations of motion (AERO_MODEL.md §5, §6, §8, §9). Pure: x, controls in; ẋ out.

State (GTM order) x = [u v w (ft/s), p q r (rad/s), lat lon (rad), h (ft), φ θ ψ (rad)].
Controls: surface deflections [deg] by name (aero.SURFACES) and throttle [%] per engine.
"""

from __future__ import annotations

import json
import math
from typing import Any
from dataclasses import dataclass

import numpy as np

from plant_service.gtm import PARAMS, aero, kernel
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
        self._mass_cache: dict[tuple, Any] = {}
        self.static_args = (*kernel.pack_tables(self.db), self._flap_derivatives(), self._airframe_vector(),
                             np.array([self.r_ref, *self.engine_pos, *self.engine_axis]),
                             *self._engine_curves())

    def _flap_derivatives(self) -> np.ndarray:
        return np.array([self.db.flaps[name] for name in ("FLAPLOB", "FLAPLIB", "FLAPRIB", "FLAPROB")])

    def _airframe_vector(self) -> np.ndarray:
        a = np.zeros(kernel.N_AIRFRAME)
        a[kernel.A_S_FT2], a[kernel.A_CBAR_FT], a[kernel.A_B_FT] = self.geo.S_ft2, self.geo.cbar_ft, self.geo.b_ft
        a[kernel.A_G_FTPS2], a[kernel.A_EARTH_RADIUS_FT] = self.g, self.earth_radius_ft
        a[kernel.A_EARTH_RADIUS_GEOP_FT] = self.params["atmosphere"]["earth_radius_geopotential_ft"]
        a[kernel.A_P_SL_PSF] = self.params["atmosphere"]["p_sl_psf"]
        a[kernel.A_ROTOR_INERTIA] = self.rotor_inertia
        a[kernel.A_RAM_DRAG] = self.params["engines"]["ram_drag_coef"]
        a[kernel.A_LEGACY_ENGINE] = self.parameter_set == "2009"
        a[kernel.A_AERO_ON], a[kernel.A_THRUST_ON] = self.aerodynamics, self.thrust
        return a

    def _engine_curves(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(throttle % → N % polynomial, N % → thrust lbf polynomial, 2009 rows handle %, N %, lbf)."""
        e, legacy = self.params["engines"], self.params["legacy_2009_T2_mass_properties_validation_only"]
        return (np.array(e["throttle_to_rpm_pct_poly"], dtype=float),
                np.array(e["rpm_pct_to_thrust_poly_lbf"], dtype=float),
                np.array([legacy["thrust_model_handle_pct"], legacy["thrust_model_rpm_pct"],
                          legacy["thrust_model_thrust_lbf"]], dtype=float))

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

    # -- equations of motion (§9), compiled ----------------------------------------------------
    def airframe_args(self, damage_case: int = 0, gear_down: bool = False) -> tuple:
        """The kernel's aircraft arguments after the state, surfaces and wind: tables, airframe
        scalars, geometry, engine curves, mass vector (plant_service.gtm.kernel)."""
        return (*self.static_args, self.mass_vector(damage_case, gear_down))

    def mass_vector(self, damage_case: int = 0, gear_down: bool = False) -> np.ndarray:
        """[m, CG (3), I (9), I⁻¹ (9)] of mass_properties, the kernel's form."""
        key = ("vector", damage_case, gear_down)
        if key not in self._mass_cache:
            mass, cg, inertia = self.mass_properties(damage_case, gear_down)
            self._mass_cache[key] = np.concatenate([[mass], cg, inertia.ravel(), np.linalg.inv(inertia).ravel()])
        return self._mass_cache[key]

    def surface_gains(self, damage_case: int = 0, surface_gains: dict | None = None) -> np.ndarray:
        """Effectiveness per surface (aero.SURFACES order): the loss-of-effectiveness failures, and 0
        on the surfaces the damage case removes."""
        gains = np.ones(len(aero.SURFACES))
        for name, value in (surface_gains or {}).items():
            gains[aero.SURFACES.index(name)] = value
        if damage_case:
            for name in self.params["damage_cases"][damage_case - 1]["surface_gains_zero"]:
                gains[aero.SURFACES.index(name)] = 0.0
        return gains

    def derivative(self, x: np.ndarray, controls: dict, damage_case: int = 0,
                   surface_gains: dict | None = None, wind_body_ftps=(0.0, 0.0, 0.0)) -> np.ndarray:
        """ẋ for the 12-state rigid body (kernel.derivative); controls: surfaces [deg], 'throttle_left_pct',
        'throttle_right_pct'; surface_gains: effectiveness per surface (loss-of-effectiveness failures),
        times the damage gains; wind_body_ftps: air velocity over the ground in body axes (steady wind
        and gusts)."""
        surfaces = np.array([float(controls.get(k, 0.0)) for k in aero.SURFACES])
        return kernel.derivative(np.ascontiguousarray(x, dtype=float), surfaces,
                                 float(controls.get("throttle_left_pct", 0.0)),
                                 float(controls.get("throttle_right_pct", 0.0)), damage_case,
                                 self.surface_gains(damage_case, surface_gains),
                                 np.ascontiguousarray(wind_body_ftps, dtype=float),
                                 *self.airframe_args(damage_case, controls.get("GEAR", 0.0) >= 0.5))
