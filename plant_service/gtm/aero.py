"""GTM T2 aerodynamic database, AERO_MODEL.md §2–4 (GTM_DesignSim's polynomial database): the
tables and the constants that assemble them (plant_service.gtm.kernel does the assembly):

C = C_bas(α, β) + [case > 0]·C_dmg(α, β, case) + Σ_k g_k ΔC_k + C_rate, body axes,
C = [CX CY CZ Cl Cm Cn], α and β in deg, surfaces in deg, rates in rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from plant_service.gtm.tables import Table

DATA = Path(__file__).resolve().parents[1] / "gtm_data" / "gtm_t2_aero.npz"

SURFACES = ("ELLOB", "ELLIB", "ELRIB", "ELROB", "STAB", "AILL", "AILR", "RUDU", "RUDL",
            "SPLLIB", "SPLLOB", "SPLRIB", "SPLROB", "FLAPLOB", "FLAPLIB", "FLAPRIB", "FLAPROB", "GEAR")
# shares of a segment in its group's table, per coefficient [CX CY CZ Cl Cm Cn]
SPOILER_IB = (.45, .45, .45, .26, .45, .26)
SPOILER_OB = (.55, .55, .55, .74, .55, .74)
RUDDER_UPPER = (.5, .5, .5, .67, .67, .5)
RUDDER_LOWER = (.5, .5, .5, .33, .33, .5)
ELEVATOR_SPAN = {"ELLOB": -0.07, "ELLIB": -0.03, "ELRIB": 0.03, "ELROB": 0.07}   # span station, fraction of b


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
