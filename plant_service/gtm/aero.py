"""GTM T2 aerodynamic coefficients, AERO_MODEL.md §2–4 (GTM_DesignSim's polynomial database).

C = C_bas(α, β) + [case > 0]·C_dmg(α, β, case) + Σ_k g_k ΔC_k + C_rate, body axes,
C = [CX CY CZ Cl Cm Cn], α and β in deg, surfaces in deg, rates in rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from plant_service.gtm.tables import Table

DATA = Path(__file__).resolve().parents[1] / "gtm_data" / "gtm_t2_aero.npz"

SURFACES = ("ELLOB", "ELLIB", "ELRIB", "ELROB", "STAB", "AILL", "AILR", "RUDU", "RUDL",
            "SPLLIB", "SPLLOB", "SPLRIB", "SPLROB", "FLAPLOB", "FLAPLIB", "FLAPRIB", "FLAPROB", "GEAR")
MIRROR = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])          # M(·): negates CY, Cl, Cn
SPOILER_IB = np.array([.45, .45, .45, .26, .45, .26])
SPOILER_OB = np.array([.55, .55, .55, .74, .55, .74])
RUDDER_UPPER = np.array([.5, .5, .5, .67, .67, .5])
RUDDER_LOWER = np.array([.5, .5, .5, .33, .33, .5])
ELEVATOR_SPAN = {"ELLOB": -0.07, "ELLIB": -0.03, "ELRIB": 0.03, "ELROB": 0.07}
XZM = [0, 2, 4]   # [CX CZ Cm] slots
YLN = [1, 3, 5]   # [CY Cl Cn] slots


@dataclass(frozen=True)
class Geometry:
    S_ft2: float
    cbar_ft: float
    b_ft: float


class AeroDatabase:
    """All tables of the database, loaded from the project's own copy."""

    def __init__(self, path: Path = DATA):
        d = np.load(path)
        a = lambda name: d[f"{name}/alpha"]  # noqa: E731
        self.bas = Table([a("C6_bas"), d["C6_bas/beta"]], d["C6_bas/data"], name="C6_bas")
        self.ele = Table([a("dC3_ele"), d["dC3_ele/beta"], d["dC3_ele/stab"], d["dC3_ele/elev"]],
                         d["dC3_ele/data"], name="dC3_ele")
        self.ail = Table([a("dC6_ail"), d["dC6_ail/beta"], d["dC6_ail/ail"]], d["dC6_ail/data"], name="dC6_ail")
        self.rud = Table([a("dC6_rud"), d["dC6_rud/beta"], d["dC6_rud/rud"]], d["dC6_rud/data"], name="dC6_rud")
        self.spo = Table([a("dC6_spo"), d["dC6_spo/beta"], d["dC6_spo/spo"]], d["dC6_spo/data"], name="dC6_spo")
        self.lgr = Table([a("dC3_lgr"), np.array([0.0, 1.0])], d["dC3_lgr/data"], name="dC3_lgr")
        self.flaps = {k: d[f"flaps/{k.lower()}"] for k in ("FLAPLOB", "FLAPLIB", "FLAPRIB", "FLAPROB")}
        self.rate_tables = {}
        for hold in (False, True):
            self.rate_tables[hold] = (
                Table([a("dC3_p"), d["dC3_p/phat"]], d["dC3_p/data"], hold=hold, name="dC3_p"),
                Table([a("dC3_q"), d["dC3_q/qhat"]], d["dC3_q/data"], hold=hold, name="dC3_q"),
                Table([a("dC3_r"), d["dC3_r/rhat"]], d["dC3_r/data"], hold=hold, name="dC3_r"))
        self.w = Table([a("dC6_w"), d["dC6_w/what"], d["dC6_w/beta"]], d["dC6_w/data"], name="dC6_w")
        cases = np.arange(1.0, 7.0)
        self.dmg_bas = Table([d["dC6_damage/bas/alpha"], d["dC6_damage/bas/beta"], cases],
                             d["dC6_damage/bas/data"], hold=True, name="dC6_damage.bas")
        self.dmg_scale = Table([d["dC6_damage/ddscale/alpha"], cases, np.arange(3.0)],
                               d["dC6_damage/ddscale/data"], hold=True, name="ddscale")
        self.dmg_inc = Table([d["dC6_damage/ddinc/alpha"], cases, np.arange(3.0)],
                             d["dC6_damage/ddinc/data"], hold=False, name="ddinc")
        self.case_names = [str(n) for n in d["dC6_damage/cases"]]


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
    looked_up: dict = {}

    def look(table, *point):
        """Each distinct look-up once per evaluation (segments at equal deflections share it)."""
        key = (table.name, point)
        if key not in looked_up:
            looked_up[key] = table(*point)
        return looked_up[key]

    c = db.bas(al, be).copy()
    if damage_case:
        c += db.dmg_bas(al, be, damage_case)
    # ailerons: right looked up directly, left at −β and mirrored
    c += gain("AILR") * look(db.ail, al, be, s["AILR"])
    c += gain("AILL") * MIRROR * look(db.ail, al, -be, s["AILL"])
    # spoilers (right wing table), inboard/outboard shares
    for side, sign, mirror in (("R", 1.0, 1.0), ("L", -1.0, MIRROR)):
        for seg, share in (("IB", SPOILER_IB), ("OB", SPOILER_OB)):
            name = f"SPL{side}{seg}"
            c += gain(name) * share * mirror * look(db.spo, al, sign * be, s[name])
    # rudder segments: table has negative deflections only
    for name, share in (("RUDU", RUDDER_UPPER), ("RUDL", RUDDER_LOWER)):
        d = s[name]
        sgn = -1.0 if d >= 0 else 1.0
        t = look(db.rud, al, sgn * be, -abs(d)).copy()
        t[YLN] *= sgn
        c += gain(name) * share * t
    # stabilizer and elevator segments
    e0 = look(db.ele, al, be, s["STAB"], 0.0)
    c[XZM] += gain("STAB") * e0
    for name, span in ELEVATOR_SPAN.items():
        inc = 0.25 * (look(db.ele, al, be, s["STAB"], s[name]) - e0)        # [CX CZ Cm]
        seg = np.zeros(6)
        seg[XZM] = inc
        seg[3] += span * inc[1]
        seg[5] -= span * inc[0]
        c += gain(name) * seg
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
