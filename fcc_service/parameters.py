"""The FCC's tunables as MAVLink parameters (pure: names, ranges, get and set on a controller).

Served over the MAVLink parameter protocol by the node (PARAM_REQUEST_LIST / PARAM_REQUEST_READ /
PARAM_SET → PARAM_VALUE). A value out of range or not finite is refused: the parameter keeps its
value, and the reply says so by carrying it. Only changes that keep the §7.3 bounds are offered:
FTC_GAMMA_SCL scales Ds down (0 < s ≤ 1 keeps 0 < Ds S Ds < 2I, (7.3.23)); the gains themselves,
the reference model and the design model are fixed for a run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from fcc_service.controller import FlightController
from fcc_service.mrac import DiscreteMRAC

REFERENCE_PROFILE, REFERENCE_SETPOINT = 0, 1       # FTC_REF_SRC: the scenario's profile | the bus setpoint


@dataclass(frozen=True)
class Param:
    name: str                                      # ≤ 16 characters (MAVLink param_id)
    low: float
    high: float
    doc: str
    get: Callable[[], float]
    set: Callable[[float], None]
    integer: bool = False


class Parameters:
    def __init__(self, controller: FlightController):
        self.controller = controller
        self.reference_source = REFERENCE_PROFILE
        mrac = controller.mrac        # a fcc_service.law.ControlLaw
        robust = mrac if isinstance(mrac, DiscreteMRAC) else None     # the law with §7.3's robust options
        self._gamma_scale = 1.0

        def set_gamma_scale(v: float) -> None:
            """The adaptation gain the law's bounds name (Ds of (7.3.23), (3.3.15); Sp of (6.2.24))."""
            self._gamma_scale = v
            mrac.scale_adaptation(v)

        def set_autothrottle(i: int) -> Callable[[float], None]:
            def setter(v: float) -> None:
                gains = list(controller.autothrottle)
                gains[i] = v
                controller.autothrottle = (gains[0], gains[1])
            return setter

        def set_source(v: float) -> None:
            self.reference_source = int(v)

        self.table = {p.name: p for p in (
            Param("FTC_ADAPT", 0, 1, "1: adaptive laws engaged; 0: parameters held where they are",
                  lambda: float(mrac.adapt), lambda v: setattr(mrac, "adapt", bool(v)), integer=True),
            Param("FTC_GAMMA_SCL", 1e-3, 1.0, "scale of the adaptation gains Ds or Sp (≤ 1 keeps Ds S Ds < 2I)",
                  lambda: self._gamma_scale, set_gamma_scale),
            *(() if robust is None else (                   # the chapter-7 law's dead zone and σ
                Param("FTC_DEADZONE", 0.0, 1.0, "dead zone on ‖ε‖/m (0: off)",
                      lambda: robust.dead_zone, lambda v: setattr(robust, "dead_zone", v)),
                Param("FTC_SIGMA0", 0.0, 1.0, "switching-σ leakage σ0 (0: off)",
                      lambda: robust.sigma0, lambda v: setattr(robust, "sigma0", v)))),
            Param("FTC_AT_KP", 0.0, 1.0, "autothrottle: throttle fraction per ft/s of airspeed error",
                  lambda: controller.autothrottle[0], set_autothrottle(0)),
            Param("FTC_AT_KI", 0.0, 1.0, "autothrottle: throttle fraction per ft of integrated error",
                  lambda: controller.autothrottle[1], set_autothrottle(1)),
            Param("FTC_REF_SRC", 0, 1, "reference: 0 the scenario's profile, 1 the bus setpoint "
                                       "(SET_ATTITUDE_TARGET)", lambda: float(self.reference_source), set_source,
                  integer=True),
        )}

    @property
    def names(self) -> list[str]:
        return list(self.table)

    def get(self, name: str) -> float:
        return float(self.table[name].get())

    def set(self, name: str, value: float) -> str | None:
        """Apply a value; returns None, or why it was refused (the parameter is then unchanged)."""
        if name not in self.table:
            return f"unknown parameter {name!r}; known: {self.names}"
        p = self.table[name]
        if not math.isfinite(value) or not p.low <= value <= p.high:
            return f"{name} = {value} outside [{p.low}, {p.high}]"
        if p.integer and value != round(value):
            return f"{name} takes whole numbers, got {value}"
        p.set(float(value))
        return None


MAX_SETPOINT_OFFSET_RAD = math.radians(30.0)       # the MRAC works around a linearization: larger offsets refused


def attitude_reference(q, x0: np.ndarray, state_names, channels: int) -> np.ndarray:
    """r (rad, Δ from trim) per reference channel (θ, ψ, φ order) from a SET_ATTITUDE_TARGET
    quaternion [w, x, y, z]; the heading difference wrapped to (−π, π]. ValueError for a quaternion
    that is not a unit one, or an attitude more than MAX_SETPOINT_OFFSET_RAD from trim."""
    from ftc_bus.messages import quaternion_to_euler

    norm = math.sqrt(sum(float(v) ** 2 for v in q))
    if not abs(norm - 1.0) < 1e-3:
        raise ValueError(f"attitude quaternion {list(q)} is not a unit quaternion (norm {norm:.4g})")
    phi, theta, psi = quaternion_to_euler(q)
    trim = {n: x0[state_names.index(n)] for n in ("phi_rad", "theta_rad", "psi_rad")}
    dpsi = (psi - trim["psi_rad"] + math.pi) % (2 * math.pi) - math.pi
    r = np.array([theta - trim["theta_rad"], dpsi, phi - trim["phi_rad"]][:channels])
    if np.abs(r).max() > MAX_SETPOINT_OFFSET_RAD:
        raise ValueError(f"attitude setpoint {np.degrees(r).round(1).tolist()} deg from trim is beyond "
                         f"±{math.degrees(MAX_SETPOINT_OFFSET_RAD):.0f} deg")
    return r
