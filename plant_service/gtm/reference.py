"""The GTM plant's equations in readable NumPy: the test oracle of the compiled kernel
(plant_service.gtm.kernel, .sample_step), never flown.

`derivative` is the rigid body's ẋ (AERO_MODEL.md §2–9), `step` one whole sample of a
NonlinearGTM (servos and delays, chapter 8's nonlinearities, engine lag, turbulence, RK4) on the
plant's flat state vector. tests/test_gtm_kernel.py holds the kernel to these.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from plant_service.gtm import actuators, turbulence
from plant_service.gtm.aero import (ELEVATOR_SPAN, RUDDER_LOWER, RUDDER_UPPER, SPOILER_IB, SPOILER_OB,
                                    SURFACES, AeroDatabase, Geometry)
from plant_service.gtm.model import GTM, Atmosphere, dcm_body_from_ned
from plant_service.gtm.sample_step import GUST, LAG, RIGID, SENSED_ROW, SERVO, SJA_LOWEST_DEG, TIME, TURBULENCE

MIRROR = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])          # M(·): negates CY, Cl, Cn
XZM = [0, 2, 4]   # [CX CZ Cm] slots
YLN = [1, 3, 5]   # [CY Cl Cn] slots


def _rate_hats(p, q, r, tas_ftps, geo: Geometry):
    v_n = 1.689 * min(max(tas_ftps * 0.592487, 1.0), 1e4)      # knots -> ft/s normalising speed (§4)
    return p * geo.b_ft / (2 * v_n), q * geo.cbar_ft / (2 * v_n), r * geo.b_ft / (2 * v_n), v_n


def _kalviste_blend(alpha_deg, beta_deg, p, q, r):
    """Spin Ω about the velocity vector and the oscillatory body rates (§4, hybrid Kalviste blend)."""
    ca, sa = math.cos(math.radians(alpha_deg)), math.sin(math.radians(alpha_deg))
    cb, sb = math.cos(math.radians(beta_deg)), math.sin(math.radians(beta_deg))
    # B: spin from r
    if r != 0 and sa * cb != 0:
        omega = r / (sa * cb)
        p_osc = p - omega * ca * cb
        if abs(p_osc) <= abs(p) and p_osc * p >= 0:
            return omega, (p_osc, q - omega * sb, 0.0)
    # A: spin from p
    if p != 0 and ca * cb != 0:
        omega = p / (ca * cb)
        r_osc = r - omega * sa * cb
        if abs(r_osc) <= abs(r) and r_osc * r >= 0:
            return omega, (0.0, q - omega * sb, r_osc)
    return 0.0, (p, q, r)


def coefficients(db: AeroDatabase, geo: Geometry, alpha_deg: float, beta_deg: float, p: float, q: float,
                 r: float, tas_ftps: float, surfaces: dict, damage_case: int = 0,
                 damage_gains: dict | None = None) -> np.ndarray:
    """[CX CY CZ Cl Cm Cn] about the reference CG (25 % MAC), AERO_MODEL.md §3–4."""
    al, be = alpha_deg, beta_deg
    s = {k: float(surfaces.get(k, 0.0)) for k in SURFACES}
    g = damage_gains or {}
    gain = lambda k: g.get(k, 1.0)  # noqa: E731
    c = db.bas(al, be).copy()
    if damage_case:
        c += db.dmg_bas(al, be, damage_case)
    # ailerons: right looked up directly, left at −β and mirrored
    c += gain("AILR") * db.ail(al, be, s["AILR"])
    c += gain("AILL") * MIRROR * db.ail(al, -be, s["AILL"])
    # spoilers (right wing table), inboard/outboard shares
    for side, sign, mirror in (("R", 1.0, 1.0), ("L", -1.0, MIRROR)):
        for seg, share in (("IB", np.array(SPOILER_IB)), ("OB", np.array(SPOILER_OB))):
            name = f"SPL{side}{seg}"
            c += gain(name) * share * mirror * db.spo(al, sign * be, s[name])
    # rudder segments: table has negative deflections only
    for name, share in (("RUDU", np.array(RUDDER_UPPER)), ("RUDL", np.array(RUDDER_LOWER))):
        d = s[name]
        sgn = -1.0 if d >= 0 else 1.0
        t = db.rud(al, sgn * be, -abs(d)).copy()
        t[YLN] *= sgn
        c += gain(name) * share * t
    # stabilizer and elevator segments
    e0 = db.ele(al, be, s["STAB"], 0.0)
    c[XZM] += gain("STAB") * e0
    for name, span in ELEVATOR_SPAN.items():
        inc = 0.25 * (db.ele(al, be, s["STAB"], s[name]) - e0)        # [CX CZ Cm]
        segment = np.zeros(6)
        segment[XZM] = inc
        segment[3] += span * inc[1]
        segment[5] -= span * inc[0]
        c += gain(name) * segment
    for name, deriv in db.flaps.items():
        c += gain(name) * deriv * s[name]
    c[XZM] += gain("GEAR") * db.lgr(al, 1.0 if s["GEAR"] != 0 else 0.0)
    c += rate_coefficients(db, geo, al, be, p, q, r, tas_ftps, damage_case)
    return c


def rate_coefficients(db: AeroDatabase, geo: Geometry, al, be, p, q, r, tas_ftps, damage_case: int) -> np.ndarray:
    out = np.zeros(6)
    if damage_case:
        ph, qh, rh, _ = _rate_hats(p, q, r, tas_ftps, geo)
        tp, tq, tr = db.rate_tables[True]
        for axis, table, hat, slots in ((0, tp, ph, YLN), (1, tq, qh, XZM), (2, tr, rh, YLN)):
            f = np.zeros(6)
            f[slots] = table(al, hat)
            out += db.dmg_scale(al, damage_case, axis) * f
            out[1] += db.dmg_inc(al, damage_case, axis)[1] * hat   # only the CY slice of ddinc is wired
        return out
    omega, (po, qo, ro) = _kalviste_blend(al, be, p, q, r)
    ph, qh, rh, v_n = _rate_hats(po, qo, ro, tas_ftps, geo)
    what = min(max(omega * geo.b_ft / (2 * v_n), -0.5), 0.5)
    tp, tq, tr = db.rate_tables[False]
    out += db.w(al, what, be)
    out[YLN] += tp(al, ph)
    out[XZM] += tq(al, qh)
    out[YLN] += tr(al, rh)
    return out


def cross(a, b) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def engine_rpm_pct(gtm: GTM, throttle_pct: float) -> float:
    if gtm.parameter_set == "2009":
        legacy = gtm.params["legacy_2009_T2_mass_properties_validation_only"]
        return float(np.interp(throttle_pct, legacy["thrust_model_handle_pct"], legacy["thrust_model_rpm_pct"]))
    return float(np.polyval(gtm.params["engines"]["throttle_to_rpm_pct_poly"], throttle_pct))


def engine_thrust_lbf(gtm: GTM, rpm_pct: float, atm: Atmosphere, qbar_psf: float) -> float:
    p_ratio = atm.p_psf / gtm.params["atmosphere"]["p_sl_psf"]
    if gtm.parameter_set == "2009":
        legacy = gtm.params["legacy_2009_T2_mass_properties_validation_only"]
        return float(np.interp(rpm_pct, legacy["thrust_model_rpm_pct"], legacy["thrust_model_thrust_lbf"])) * p_ratio
    e = gtm.params["engines"]
    return max(0.0, float(np.polyval(e["rpm_pct_to_thrust_poly_lbf"], rpm_pct)) * p_ratio
               - e["ram_drag_coef"] * qbar_psf * gtm.geo.S_ft2)


def derivative(gtm: GTM, x: np.ndarray, controls: dict, damage_case: int = 0,
               surface_gains: dict | None = None, wind_body_ftps=(0.0, 0.0, 0.0)) -> np.ndarray:
    """ẋ for the 12-state rigid body, as GTM.derivative."""
    u, v, w, p, q, r, lat, lon, h, phi, theta, psi = x
    gear_down = controls.get("GEAR", 0.0) >= 0.5
    mass, r_cg, inertia = gtm.mass_properties(damage_case, gear_down)
    tas, alpha, beta, qbar, _eas, atm = gtm.air_data(x, wind_body_ftps)
    gains = dict(surface_gains or {})
    if damage_case:
        gains.update({k: 0.0 for k in gtm.params["damage_cases"][damage_case - 1]["surface_gains_zero"]})
    c = (coefficients(gtm.db, gtm.geo, alpha, beta, p, q, r, tas, controls, damage_case, gains)
         if gtm.aerodynamics else np.zeros(6))
    qs = qbar * gtm.geo.S_ft2
    force = qs * c[[0, 1, 2]]
    moment = qs * np.array([gtm.geo.b_ft * c[3], gtm.geo.cbar_ft * c[4], gtm.geo.b_ft * c[5]])
    moment = moment + cross(gtm.r_ref - r_cg, force)            # transfer to the CG (§5)
    omega = np.array([p, q, r])
    h_rotor = np.zeros(3)
    for side, pos, axis in (("left", gtm.engine_pos[0], gtm.engine_axis[0]),
                            ("right", gtm.engine_pos[1], gtm.engine_axis[1])):
        if not gtm.thrust:
            break
        n_pct = engine_rpm_pct(gtm, controls.get(f"throttle_{side}_pct", 0.0))
        thrust = engine_thrust_lbf(gtm, n_pct, atm, qbar) * axis
        force = force + thrust
        moment = moment + cross(pos - r_cg, thrust)
        h_rotor = h_rotor + gtm.rotor_inertia * (2 * math.pi / 60) * 1230 * n_pct * axis
    moment = moment + cross(omega, h_rotor)                       # sign as GTM_DesignSim (§6)
    dcm = dcm_body_from_ned(phi, theta, psi)
    force = force + dcm @ np.array([0.0, 0.0, mass * gtm.g])
    vel = np.array([u, v, w])
    v_dot = force / mass - cross(omega, vel)
    omega_dot = np.linalg.solve(inertia, moment - cross(omega, inertia @ omega))
    sph, cph, tth, cth = math.sin(phi), math.cos(phi), math.tan(theta), math.cos(theta)
    euler_dot = [p + tth * (q * sph + r * cph), q * cph - r * sph, (q * sph + r * cph) / cth]
    v_ned = dcm.T @ vel
    rad = gtm.earth_radius_ft + h
    pos_dot = [v_ned[0] / rad, v_ned[1] / (rad * math.cos(lat)), -v_ned[2]]
    return np.concatenate([v_dot, omega_dot, pos_dot, euler_dot])


def _rk4(plant, x, controls, damage_case, gains, wind_body):
    f = lambda state: derivative(plant.gtm, state, controls, damage_case, gains, wind_body)  # noqa: E731
    h = plant.period_s / plant.substeps
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def _apply_dead_zone(surfaces, index, trim, b_l, b_r):
    v = surfaces[index] - trim
    out = surfaces.copy()
    out[index] = trim + np.where(v >= b_r, v - b_r, np.where(v <= b_l, v - b_l, 0.0))
    return out


def _apply_backlash(surfaces, held, index, trim, b_l, b_r):
    v = surfaces[index] - trim
    y = np.minimum(np.maximum(held, v - b_r), v - b_l)
    out = surfaces.copy()
    out[index] = trim + y
    return out, y


def _apply_sja(surfaces, index, trim, theta1, theta2, lowest_deg):
    v = np.maximum(surfaces[index] - trim, theta1 / (theta2 + lowest_deg))
    out = surfaces.copy()
    out[index] = trim + theta2 - theta1 / v
    return out


def step(plant, state: np.ndarray, u: np.ndarray, faults, rng: np.random.Generator) -> np.ndarray:
    """The flat state one sample on (NonlinearGTM.step), u held, under the active faults; the
    turbulence draws its noise from rng as the plant does."""
    lay = plant.layout
    spec = plant.actuators
    controls = plant.controls(u)
    command = plant.servo_commands(u)
    failures = {k: f for k, f in faults.actuators.items() if f.mode != "loss"}
    gains = {k: f.value for k, f in faults.actuators.items() if f.mode == "loss"}
    rows = lambda at, n, width: [state[at + i * width: at + (i + 1) * width].copy() for i in range(n)]  # noqa: E731
    servos = actuators.ActuatorState(state[SERVO:SERVO + 16].copy(),
                                     tuple(rows(lay.commands, lay.command_delay_steps, 16)),
                                     tuple(rows(lay.outputs, lay.output_delay_steps, 16)))
    sensed = deque(rows(lay.sensed, lay.sensor_delay_steps + 1, SENSED_ROW))
    rigid, lag = state[RIGID:RIGID + 12].copy(), state[LAG:LAG + 2].copy()
    filters, gust = state[TURBULENCE:TURBULENCE + 5].copy(), state[GUST:GUST + 3].copy()
    backlash = state[lay.backlash:lay.size].copy()
    h = plant.period_s / plant.substeps
    t_s = float(state[TIME])
    throttle_cmd_pct = 100.0 * u[3]
    for _ in range(plant.substeps):
        servos, surfaces = actuators.step(spec, servos, command, failures)
        if plant.dead_zone is not None:
            surfaces = _apply_dead_zone(surfaces, *plant.dead_zone)
        if plant.backlash is not None:
            surfaces, backlash = _apply_backlash(surfaces, backlash, *plant.backlash)
        if plant.sja is not None:
            index, trim, theta1, theta2 = plant.sja
            surfaces = _apply_sja(surfaces, index, trim, theta1, theta2, SJA_LOWEST_DEG)
        controls.update(zip(actuators.SERVO_SURFACES, surfaces))
        lag = plant.lag_a @ lag + plant.lag_b * throttle_cmd_pct
        controls["throttle_left_pct"] = controls["throttle_right_pct"] = float(plant.lag_c @ lag)
        wind_body = np.zeros(3)
        if faults.wind is not None:
            filters, gust = turbulence.step(filters, faults.wind, float(np.linalg.norm(rigid[:3])), h, rng)
            wind_body = dcm_body_from_ned(*rigid[9:12]) @ faults.wind.ned_ftps(t_s + h / 2) + gust
        rigid = _rk4(plant, rigid, controls, faults.damage_case, gains, wind_body)
        t_s += h
        sensed.append(np.concatenate([rigid, servos.position, wind_body]))
        sensed.popleft()
    out = np.concatenate([rigid, servos.position, filters, gust, lag, [t_s], *servos.commands, *servos.outputs,
                          *sensed, backlash])
    assert out.size == lay.size
    return out
