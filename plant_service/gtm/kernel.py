"""The GTM T2 equations, compiled (numba, cached on disk): what the plant flies.

One source of truth at run time for the aerodynamic build-up (AERO_MODEL.md §2–4), forces and
moments with the engines (§5–6), the 6-DOF equations of motion (§9), the servos and loop delays
(§7), the actuator nonlinearities of chapter 8, the engine lag, Dryden turbulence and the RK4
step. `plant_service.gtm.reference` states the same equations in readable NumPy; it is this
kernel's test oracle and is never flown.

Data reach the kernel as flat arrays built once per aircraft (`pack_tables`, `GTM.airframe`):
- tables: `meta[t] = [ndim, ncoef, axes_offset, data_offset, hold, len0, len1, len2, len3]`, the
  breakpoints of every table end to end in `axes`, the C-ordered values in `data`;
- airframe: scalars at the A_* indices, geometry rows [ref CG, engine L, engine R, axis L, axis R]
  (ft, unit vectors), engine curves;
- mass: [m (slug), CG (3, ft), I (9, slug·ft²), I⁻¹ (9)] for the damage case flown.

Surfaces are deflections in deg in aero.SURFACES order (18), servos in actuators.SERVO_SURFACES
order (16). The first call compiles (tens of seconds); `python -m plant_service.gtm.kernel` warms
the on-disk cache, which scripts/setup.sh does.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plant_service.gtm.aero import (ELEVATOR_SPAN, RUDDER_LOWER, RUDDER_UPPER, SPOILER_IB, SPOILER_OB,
                                    SURFACES)

# --- tables -------------------------------------------------------------------------------------
(T_BAS, T_ELE, T_AIL, T_RUD, T_SPO, T_LGR, T_W, T_P, T_Q, T_R, T_P_HOLD, T_Q_HOLD, T_R_HOLD,
 T_DMG_BAS, T_DMG_SCALE, T_DMG_INC) = range(16)

# --- aero.SURFACES indices ----------------------------------------------------------------------
STAB, AILL, AILR, RUDU, RUDL, SPLLIB, SPLLOB, SPLRIB, SPLROB, GEAR = (
    SURFACES.index(name) for name in ("STAB", "AILL", "AILR", "RUDU", "RUDL", "SPLLIB", "SPLLOB", "SPLRIB",
                                      "SPLROB", "GEAR"))
FLAPS = tuple(SURFACES.index(name) for name in ("FLAPLOB", "FLAPLIB", "FLAPRIB", "FLAPROB"))  # GTM.flap rows
N_SURFACES = len(SURFACES)
_ELEVATOR_SPANS = tuple((SURFACES.index(name), span) for name, span in ELEVATOR_SPAN.items())
N_SERVOS = 16

# --- airframe scalars ---------------------------------------------------------------------------
(A_S_FT2, A_CBAR_FT, A_B_FT, A_G_FTPS2, A_EARTH_RADIUS_FT, A_EARTH_RADIUS_GEOP_FT, A_P_SL_PSF,
 A_ROTOR_INERTIA, A_RAM_DRAG, A_LEGACY_ENGINE, A_AERO_ON, A_THRUST_ON) = range(12)
N_AIRFRAME = 12


def pack_tables(db) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(meta, axes, data) of an aero.AeroDatabase, in the T_* order."""
    tables = [db.bas, db.ele, db.ail, db.rud, db.spo, db.lgr, db.w, *db.rate_tables[False],
              *db.rate_tables[True], db.dmg_bas, db.dmg_scale, db.dmg_inc]
    meta = np.zeros((len(tables), 9), dtype=np.int64)
    axes, data = [], []
    n_axes = n_data = 0
    for t, table in enumerate(tables):
        lengths = [len(a) for a in table.axes]
        meta[t, :5] = (len(lengths), table.data.shape[-1], n_axes, n_data, int(table.hold))
        meta[t, 5:5 + len(lengths)] = lengths
        axes.extend(table.axes)
        data.append(table.data.ravel())
        n_axes += sum(lengths)
        n_data += table.data.size
    return meta, np.concatenate(axes), np.concatenate(data)


@njit(cache=True, error_model="numpy", inline="always")
def _cell(axes, offset, n, x):
    """Index i of the interval [a_i, a_i+1] used for x: bisect_right − 1, kept within 0..n − 2."""
    lo, hi = 0, n
    while lo < hi:
        mid = (lo + hi) // 2
        if x < axes[offset + mid]:
            hi = mid
        else:
            lo = mid + 1
    return min(max(lo - 1, 0), n - 2)


@njit(cache=True, error_model="numpy", inline="always")
def _axis(meta, axes, table, k, offset, x):
    """(i, t, n) on axis k of `table` whose breakpoints start at axes[offset]: x = a_i + t (a_i+1 − a_i),
    t clamped to 0..1 for a hold-edge table; (0, 0, 1) past the table's last axis."""
    if k >= meta[table, 0]:
        return 0, 0.0, 1
    n = meta[table, 5 + k]
    i = _cell(axes, offset, n, x)
    lo = axes[offset + i]
    t = (x - lo) / (axes[offset + i + 1] - lo)
    if meta[table, 4]:
        t = min(max(t, 0.0), 1.0)
    return i, t, n


# one explicit signature: the table ids are constants, which numba would otherwise compile one
# specialisation of this function for each
@njit("void(int64[:, ::1], float64[::1], float64[::1], int64, float64, float64, float64, float64, float64[::1])",
      cache=True, error_model="numpy")
def lookup(meta, axes, data, table, p0, p1, p2, p3, out):
    """Multilinear interpolation (AERO_MODEL.md §2) of `table` at (p0, …; one per axis, the rest
    ignored) into out[:ncoef]: the sum over the cell's corners of their values times the product
    of (1 − t_k) or t_k. Outside the grid it extrapolates from the end interval, or holds the edge."""
    ncoef, offset, base = meta[table, 1], meta[table, 2], meta[table, 3]
    i0, t0, n0 = _axis(meta, axes, table, 0, offset, p0)
    i1, t1, n1 = _axis(meta, axes, table, 1, offset + n0, p1)
    i2, t2, n2 = _axis(meta, axes, table, 2, offset + n0 + n1, p2)
    i3, t3, n3 = _axis(meta, axes, table, 3, offset + n0 + n1 + n2, p3)
    s3 = ncoef
    s2 = n3 * s3
    s1 = n2 * s2
    s0 = n1 * s1
    corner = base + i0 * s0 + i1 * s1 + i2 * s2 + i3 * s3
    last2 = 2 if n2 > 1 else 1
    last3 = 2 if n3 > 1 else 1
    for j in range(ncoef):
        out[j] = 0.0
    for b0 in range(2):
        w0 = t0 if b0 else 1.0 - t0
        for b1 in range(2):
            w1 = w0 * (t1 if b1 else 1.0 - t1)
            for b2 in range(last2):
                w2 = w1 * (t2 if b2 else 1.0 - t2)
                for b3 in range(last3):
                    w = w2 * (t3 if b3 else 1.0 - t3)
                    at = corner + b0 * s0 + b1 * s1 + b2 * s2 + b3 * s3
                    for j in range(ncoef):
                        out[j] += w * data[at + j]


@njit(cache=True, error_model="numpy")
def _kalviste_blend(alpha_deg, beta_deg, p, q, r):
    """Spin Ω about the velocity vector and the oscillatory body rates (§4, hybrid Kalviste blend)."""
    ca, sa = math.cos(math.radians(alpha_deg)), math.sin(math.radians(alpha_deg))
    cb, sb = math.cos(math.radians(beta_deg)), math.sin(math.radians(beta_deg))
    if r != 0 and sa * cb != 0:          # B: spin from r
        omega = r / (sa * cb)
        p_osc = p - omega * ca * cb
        if abs(p_osc) <= abs(p) and p_osc * p >= 0:
            return omega, p_osc, q - omega * sb, 0.0
    if p != 0 and ca * cb != 0:          # A: spin from p
        omega = p / (ca * cb)
        r_osc = r - omega * sa * cb
        if abs(r_osc) <= abs(r) and r_osc * r >= 0:
            return omega, 0.0, q - omega * sb, r_osc
    return 0.0, p, q, r


@njit(cache=True, error_model="numpy")
def _normalising_speed(tas_ftps):
    """knots → ft/s normalising speed of the rate coefficients (§4)."""
    return 1.689 * min(max(tas_ftps * 0.592487, 1.0), 1e4)


@njit(cache=True, error_model="numpy")
def coefficients(meta, axes, data, flaps, airframe, al, be, p, q, r, tas_ftps, s, gain, case, c):
    """c = [CX CY CZ Cl Cm Cn] about the reference CG (25 % MAC), AERO_MODEL.md §3–4: basic airframe,
    damage increment, surfaces (each times its effectiveness gain), rate terms. al, be in deg."""
    t = np.empty(6)
    lookup(meta, axes, data, T_BAS, al, be, 0.0, 0.0, c)
    if case:
        lookup(meta, axes, data, T_DMG_BAS, al, be, float(case), 0.0, t)
        for j in range(6):
            c[j] += t[j]
    # ailerons: right looked up directly, left at −β and mirrored (M negates CY, Cl, Cn)
    lookup(meta, axes, data, T_AIL, al, be, s[AILR], 0.0, t)
    for j in range(6):
        c[j] += gain[AILR] * t[j]
    lookup(meta, axes, data, T_AIL, al, -be, s[AILL], 0.0, t)
    for j in range(6):
        c[j] += gain[AILL] * (t[j] if j % 2 == 0 else -t[j])
    # spoilers (right-wing table): inboard/outboard shares, the left wing at −β and mirrored
    # (a segment at its neighbour's deflection reuses its look-up, here and below)
    previous, previous_sign = np.nan, 0.0
    for seg, sign in ((SPLRIB, 1.0), (SPLROB, 1.0), (SPLLIB, -1.0), (SPLLOB, -1.0)):
        if s[seg] != previous or sign != previous_sign:
            lookup(meta, axes, data, T_SPO, al, sign * be, s[seg], 0.0, t)
            previous, previous_sign = s[seg], sign
        for j in range(6):
            share = SPOILER_IB[j] if seg == SPLRIB or seg == SPLLIB else SPOILER_OB[j]
            mirror = -1.0 if sign < 0 and j % 2 == 1 else 1.0
            c[j] += gain[seg] * share * mirror * t[j]
    # rudder segments: the table has negative deflections only
    for seg in (RUDU, RUDL):
        d = s[seg]
        sgn = -1.0 if d >= 0 else 1.0
        if seg == RUDU or d != s[RUDU]:
            lookup(meta, axes, data, T_RUD, al, sgn * be, -abs(d), 0.0, t)
        for j in range(6):
            share = RUDDER_UPPER[j] if seg == RUDU else RUDDER_LOWER[j]
            c[j] += gain[seg] * share * (sgn * t[j] if j % 2 == 1 else t[j])
    # stabilizer and the four elevator segments ([CX CZ Cm] tables; a segment's CZ and CX
    # increments roll and yaw the aircraft at its span station)
    e0 = np.empty(3)
    lookup(meta, axes, data, T_ELE, al, be, s[STAB], 0.0, e0)
    c[0] += gain[STAB] * e0[0]
    c[2] += gain[STAB] * e0[1]
    c[4] += gain[STAB] * e0[2]
    previous = np.nan
    for seg, span in _ELEVATOR_SPANS:
        if s[seg] != previous:
            lookup(meta, axes, data, T_ELE, al, be, s[STAB], s[seg], t)
            previous = s[seg]
        inc_x, inc_z, inc_m = 0.25 * (t[0] - e0[0]), 0.25 * (t[1] - e0[1]), 0.25 * (t[2] - e0[2])
        c[0] += gain[seg] * inc_x
        c[2] += gain[seg] * inc_z
        c[3] += gain[seg] * span * inc_z
        c[4] += gain[seg] * inc_m
        c[5] += gain[seg] * (-span * inc_x)
    for k in range(4):
        seg = FLAPS[k]
        for j in range(6):
            c[j] += gain[seg] * flaps[k, j] * s[seg]
    lookup(meta, axes, data, T_LGR, al, 1.0 if s[GEAR] != 0 else 0.0, 0.0, 0.0, t)
    c[0] += gain[GEAR] * t[0]
    c[2] += gain[GEAR] * t[1]
    c[4] += gain[GEAR] * t[2]
    _add_rate_coefficients(meta, axes, data, airframe, al, be, p, q, r, tas_ftps, case, c, t)


@njit(cache=True, error_model="numpy")
def _add_rate_coefficients(meta, axes, data, airframe, al, be, p, q, r, tas_ftps, case, c, t):
    """The rate terms (§4): damaged, the hold-edge rate tables scaled and incremented per case;
    healthy, the Kalviste-blended oscillatory rates and the spin coefficient."""
    b, cbar = airframe[A_B_FT], airframe[A_CBAR_FT]
    v_n = _normalising_speed(tas_ftps)
    if case:
        scale = np.empty(6)
        inc = np.empty(6)
        for axis in range(3):
            hat = (p * b if axis == 0 else (q * cbar if axis == 1 else r * b)) / (2 * v_n)
            lookup(meta, axes, data, T_P_HOLD + axis, al, hat, 0.0, 0.0, t)
            lookup(meta, axes, data, T_DMG_SCALE, al, float(case), float(axis), 0.0, scale)
            if axis == 1:          # [CX CZ Cm]
                c[0] += scale[0] * t[0]
                c[2] += scale[2] * t[1]
                c[4] += scale[4] * t[2]
            else:                  # [CY Cl Cn]
                c[1] += scale[1] * t[0]
                c[3] += scale[3] * t[1]
                c[5] += scale[5] * t[2]
            lookup(meta, axes, data, T_DMG_INC, al, float(case), float(axis), 0.0, inc)
            c[1] += inc[1] * hat          # only the CY slice of ddinc is wired
        return
    omega, po, qo, ro = _kalviste_blend(al, be, p, q, r)
    what = min(max(omega * b / (2 * v_n), -0.5), 0.5)
    lookup(meta, axes, data, T_W, al, what, be, 0.0, t)
    for j in range(6):
        c[j] += t[j]
    lookup(meta, axes, data, T_P, al, po * b / (2 * v_n), 0.0, 0.0, t)
    c[1] += t[0]
    c[3] += t[1]
    c[5] += t[2]
    lookup(meta, axes, data, T_Q, al, qo * cbar / (2 * v_n), 0.0, 0.0, t)
    c[0] += t[0]
    c[2] += t[1]
    c[4] += t[2]
    lookup(meta, axes, data, T_R, al, ro * b / (2 * v_n), 0.0, 0.0, t)
    c[1] += t[0]
    c[3] += t[1]
    c[5] += t[2]


@njit(cache=True, error_model="numpy")
def _polyval(coefficients, x):
    y = 0.0
    for a in coefficients:
        y = y * x + a
    return y


@njit(cache=True, error_model="numpy", inline="always")
def _cross(ax, ay, az, bx, by, bz):
    """a × b for 3-vectors given by their components (no temporaries)."""
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True, error_model="numpy")
def dcm_body_from_ned(phi, theta, psi):
    """3-2-1 direction cosine matrix: v_body = DCM · v_ned."""
    cph, sph, cth, sth, cps, sps = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                                    math.cos(psi), math.sin(psi))
    return np.array([[cth * cps, cth * sps, -sth],
                     [sph * sth * cps - cph * sps, sph * sth * sps + cph * cps, sph * cth],
                     [cph * sth * cps + sph * sps, cph * sth * sps - sph * cps, cph * cth]])


@njit(cache=True, error_model="numpy")
def _static_pressure_density(h_ft, airframe):
    """1976 standard troposphere (§8): (p psf, ρ slug/ft³), geopotential altitude clamped to 0..11 km."""
    re = airframe[A_EARTH_RADIUS_GEOP_FT]
    hg = min(max(re * h_ft / (re + h_ft), 0.0), 11000.0 / 0.3048)
    temperature = 518.67 - 0.0035662 * hg
    p = 2116.22 * (temperature / 518.67) ** 5.2559
    return p, p / (1716.559 * temperature)


@njit(cache=True, error_model="numpy")
def _engine(throttle_pct, p_ratio, qbar, airframe, rpm_poly, thrust_poly, legacy):
    """(N % rpm, thrust lbf) of one engine (§6); legacy rows: handle %, N %, thrust lbf (2009 set)."""
    if airframe[A_LEGACY_ENGINE]:
        n_pct = np.interp(throttle_pct, legacy[0], legacy[1])
        return n_pct, np.interp(n_pct, legacy[1], legacy[2]) * p_ratio
    n_pct = _polyval(rpm_poly, throttle_pct)
    thrust = _polyval(thrust_poly, n_pct) * p_ratio - airframe[A_RAM_DRAG] * qbar * airframe[A_S_FT2]
    return n_pct, max(0.0, thrust)


@njit(cache=True, error_model="numpy")
def derivative(x, s, throttle_left_pct, throttle_right_pct, case, gain, wind_body,
               meta, axes, data, flaps, airframe, geometry, rpm_poly, thrust_poly, legacy, mass):
    """ẋ of the 12-state rigid body x = [u v w (ft/s), p q r (rad/s), lat lon (rad), h (ft), φ θ ψ
    (rad)] (§9), surfaces s [deg], effectiveness gain per surface, air velocity over the ground
    wind_body [ft/s, body axes]."""
    u, v, w, p, q, r, lat, h, phi, theta, psi = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[8], x[9], x[10], x[11]
    m = mass[0]
    cg_x, cg_y, cg_z = mass[1], mass[2], mass[3]
    # air data (§8)
    ua, va, wa = u - wind_body[0], v - wind_body[1], w - wind_body[2]
    tas = math.sqrt(ua * ua + va * va + wa * wa)
    alpha = math.degrees(math.atan2(wa, ua))
    beta = math.degrees(math.asin(va / tas)) if tas > 0 else 0.0
    p_psf, rho = _static_pressure_density(h, airframe)
    qbar = 0.5 * rho * tas * tas
    c = np.zeros(6)
    if airframe[A_AERO_ON]:
        coefficients(meta, axes, data, flaps, airframe, alpha, beta, p, q, r, tas, s, gain, case, c)
    qs = qbar * airframe[A_S_FT2]
    fx, fy, fz = qs * c[0], qs * c[1], qs * c[2]
    mx, my, mz = qs * airframe[A_B_FT] * c[3], qs * airframe[A_CBAR_FT] * c[4], qs * airframe[A_B_FT] * c[5]
    ref = geometry[0]
    dx, dy, dz = _cross(ref[0] - cg_x, ref[1] - cg_y, ref[2] - cg_z, fx, fy, fz)       # to the CG (§5)
    mx, my, mz = mx + dx, my + dy, mz + dz
    hx = hy = hz = 0.0                      # the rotors' angular momentum
    if airframe[A_THRUST_ON]:
        p_ratio = p_psf / airframe[A_P_SL_PSF]
        for side in range(2):
            throttle = throttle_left_pct if side == 0 else throttle_right_pct
            n_pct, thrust_lbf = _engine(throttle, p_ratio, qbar, airframe, rpm_poly, thrust_poly, legacy)
            axis, at = geometry[3 + side], geometry[1 + side]
            tx, ty, tz = thrust_lbf * axis[0], thrust_lbf * axis[1], thrust_lbf * axis[2]
            fx, fy, fz = fx + tx, fy + ty, fz + tz
            dx, dy, dz = _cross(at[0] - cg_x, at[1] - cg_y, at[2] - cg_z, tx, ty, tz)
            mx, my, mz = mx + dx, my + dy, mz + dz
            spin = airframe[A_ROTOR_INERTIA] * (2 * math.pi / 60) * 1230 * n_pct
            hx, hy, hz = hx + spin * axis[0], hy + spin * axis[1], hz + spin * axis[2]
    dx, dy, dz = _cross(p, q, r, hx, hy, hz)                        # sign as GTM_DesignSim (§6)
    mx, my, mz = mx + dx, my + dy, mz + dz
    cph, sph, cth, sth, cps, sps = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                                    math.cos(psi), math.sin(psi))
    weight = m * airframe[A_G_FTPS2]
    out = np.empty(12)
    # v̇ = F/m − ω × v, gravity along the DCM's third column [−sθ, sφcθ, cφcθ]
    cx, cy, cz = _cross(p, q, r, u, v, w)
    out[0] = (fx - sth * weight) / m - cx
    out[1] = (fy + sph * cth * weight) / m - cy
    out[2] = (fz + cph * cth * weight) / m - cz
    # ω̇ = I⁻¹ (M − ω × I ω), I and I⁻¹ row-major in mass[4:13], mass[13:22]
    j = mass[4:13]
    cx, cy, cz = _cross(p, q, r, j[0] * p + j[1] * q + j[2] * r, j[3] * p + j[4] * q + j[5] * r,
                        j[6] * p + j[7] * q + j[8] * r)
    mx, my, mz = mx - cx, my - cy, mz - cz
    k = mass[13:22]
    out[3] = k[0] * mx + k[1] * my + k[2] * mz
    out[4] = k[3] * mx + k[4] * my + k[5] * mz
    out[5] = k[6] * mx + k[7] * my + k[8] * mz
    # v_ned = DCMᵀ v (dcm_body_from_ned's rows)
    v_north = cth * cps * u + (sph * sth * cps - cph * sps) * v + (cph * sth * cps + sph * sps) * w
    v_east = cth * sps * u + (sph * sth * sps + cph * cps) * v + (cph * sth * sps - sph * cps) * w
    v_down = -sth * u + sph * cth * v + cph * cth * w
    rad = airframe[A_EARTH_RADIUS_FT] + h
    tth = math.tan(theta)
    out[6] = v_north / rad
    out[7] = v_east / (rad * math.cos(lat))
    out[8] = -v_down
    out[9] = p + tth * (q * sph + r * cph)
    out[10] = q * cph - r * sph
    out[11] = (q * sph + r * cph) / cth
    return out


@njit(cache=True, error_model="numpy")
def rk4(x, h, s, throttle_left_pct, throttle_right_pct, case, gain, wind_body,
        meta, axes, data, flaps, airframe, geometry, rpm_poly, thrust_poly, legacy, mass):
    """One classical RK4 step of length h [s] with the surfaces, throttles and wind held."""
    k1 = derivative(x, s, throttle_left_pct, throttle_right_pct, case, gain, wind_body,
                    meta, axes, data, flaps, airframe, geometry, rpm_poly, thrust_poly, legacy, mass)
    k2 = derivative(x + 0.5 * h * k1, s, throttle_left_pct, throttle_right_pct, case, gain, wind_body,
                    meta, axes, data, flaps, airframe, geometry, rpm_poly, thrust_poly, legacy, mass)
    k3 = derivative(x + 0.5 * h * k2, s, throttle_left_pct, throttle_right_pct, case, gain, wind_body,
                    meta, axes, data, flaps, airframe, geometry, rpm_poly, thrust_poly, legacy, mass)
    k4 = derivative(x + h * k3, s, throttle_left_pct, throttle_right_pct, case, gain, wind_body,
                    meta, axes, data, flaps, airframe, geometry, rpm_poly, thrust_poly, legacy, mass)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
