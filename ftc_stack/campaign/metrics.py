"""Scenario metrics and expectation checks (pure: arrays and dicts in, numbers out).

Inputs are what the ground station recorded from the bus (telemetry.npz, summary.json), the
operating-point file (trim, surface limits) and the scenario (fault onsets). Angles in deg.
"""

from __future__ import annotations

import math

import numpy as np

from ftc_bus import dialect
from ftc_stack.campaign.spec import Expectation

FTPS_PER_KT = 1.6878098571
OUTPUTS = {"theta": "tracking/e_theta_deg", "psi": "tracking/e_psi_deg"}
SURFACES = {"elevator": ("surfaces/elevator_deg", "elevator_deg"), "rudder": ("surfaces/rudder_deg", "rudder_deg")}
AT_LIMIT_DEG = 1e-3
_M = dialect.load()
FAULT_KINDS = {v: e.name.removeprefix("FTC_FAULT_KIND_") for v, e in _M.enums["FTC_FAULT_KIND"].items()}
ALERT_RAISED = _M.FTC_ALERT_STATE_RAISED


def _series(tel: dict, entity: str) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(tel.get(f"{entity}/t", [])), np.asarray(tel.get(f"{entity}/v", []))


def _rms(v: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(v ** 2))) if v.size else None


def _peak(v: np.ndarray) -> float | None:
    return float(np.max(np.abs(v))) if v.size else None


def first_onset_s(scenario) -> float | None:
    onsets = [d.at_s for d in scenario.damage] + [e.at_s for e in scenario.faults]
    return min(onsets) if onsets else None


def component_name(kind: str, component: int, servo_names, sensor_channels) -> str:
    """Alert component index -> name: servo instance (1-based, as MAV_CMD_INJECT_FAILURE) for
    actuator alerts, sensor channel index + 1 for sensor alerts; 0 = the whole aircraft."""
    if component <= 0:
        return ""
    names = servo_names if kind == "ACTUATOR" else sensor_channels if kind == "SENSOR" else ()
    return names[component - 1] if component <= len(names) else str(component)


def compute(scenario, telemetry: dict, summary: dict, op: dict, servo_names=(), sensor_channels=()) -> dict:
    onset = first_onset_s(scenario)
    m: dict = {"finished": summary.get("run_state") == "finished",
               "samples_recorded": summary.get("samples_received", 0),
               "samples_missed": summary.get("samples_missed", 0),
               "first_fault_s": onset}
    rms, rms_after, peak = {}, {}, {}
    for name, entity in OUTPUTS.items():
        t, e = _series(telemetry, entity)
        rms[name] = _rms(e)
        rms_after[name] = _rms(e[t >= (onset or 0.0)])
        peak[name] = _peak(e)
    m.update(tracking_rms_deg=rms, tracking_rms_after_fault_deg=rms_after, max_tracking_error_deg=peak)
    trim = dict(zip(op["input_names"], op["u0"]))
    limits = op["design"].get("surface_limits_deg", {})
    deflection, at_limit = {}, {}
    for name, (entity, input_name) in SURFACES.items():
        _, u = _series(telemetry, entity)
        deflection[name] = _peak(u - trim.get(input_name, 0.0)) if u.size else None
        lo, hi = limits.get(input_name, (-math.inf, math.inf))
        at_limit[name] = int(np.sum((u <= lo + AT_LIMIT_DEG) | (u >= hi - AT_LIMIT_DEG)))
    m.update(max_surface_deflection_deg=deflection, surface_limit_samples=at_limit)
    _, phi = _series(telemetry, "attitude/phi_deg")
    _, vt = _series(telemetry, "airspeed_ftps")
    _, theta_norm = _series(telemetry, "fcc/theta_norm")
    m.update(max_bank_deg=_peak(phi),
             airspeed_kts_min=float(vt.min() / FTPS_PER_KT) if vt.size else None,
             airspeed_kts_max=float(vt.max() / FTPS_PER_KT) if vt.size else None,
             theta_norm_final=float(theta_norm[-1]) if theta_norm.size else None)
    m.update(_alerts(summary.get("alerts", []), onset, servo_names, sensor_channels))
    return m


def _alerts(alerts: list, onset: float | None, servo_names, sensor_channels) -> dict:
    detector = [a for a in alerts if str(a.get("source", "")).startswith("detector")
                and a.get("state") == ALERT_RAISED]
    other = [a for a in alerts if not str(a.get("source", "")).startswith("detector")]
    before = [a for a in detector if onset is None or a["time_s"] < onset]
    after = [a for a in detector if onset is not None and a["time_s"] >= onset]
    first = after[0] if after else None
    isolated = None
    if first is not None:
        kind = FAULT_KINDS.get(first.get("kind"), str(first.get("kind")))
        component = component_name(kind, int(first.get("component", 0)), servo_names, sensor_channels)
        isolated = f"{kind}/{component}" if component else kind
    return {"detector_alerts": len(detector), "false_alarms": len(before),
            "detection_time_s": None if first is None else first["time_s"],
            "detection_delay_s": None if first is None else first["time_s"] - onset,
            "onset_estimate_s": None if first is None else first.get("onset_s"),
            "isolated": isolated, "other_alerts": [f"{a['source']}: {a['text']}" for a in other]}


def _worst(values: dict) -> float | None:
    present = [v for v in values.values() if v is not None]
    return max(present) if present else None


def evaluate(expectations: tuple[Expectation, ...], metrics: dict) -> list[dict]:
    """Each expectation with the measured value and pass/fail."""
    out = []
    for exp in expectations:
        actual, passed = _check(exp, metrics)
        out.append({"name": exp.name, "expected": exp.value, "actual": actual, "passed": bool(passed)})
    return out


def _check(exp: Expectation, m: dict):
    name, want = exp.name, exp.value
    if name == "finished":
        return m["finished"], m["finished"] == want
    if name == "no_false_alarm":
        return m["false_alarms"], (m["false_alarms"] == 0) == want
    if name == "no_alarm":
        return m["detector_alerts"], (m["detector_alerts"] == 0) == want
    if name == "detected_within_s":
        delay = m["detection_delay_s"]
        return delay, delay is not None and delay <= want
    if name == "isolated":
        got = m["isolated"]
        return got, got is not None and (got == want or ("/" not in want and got.split("/")[0] == want))
    if name in ("tracking_rms_deg", "tracking_rms_after_fault_deg", "max_tracking_error_deg"):
        worst = _worst(m[name])
        return worst, worst is not None and m["finished"] and worst <= want
    if name == "surfaces_within_limits":
        at_limit = sum(m["surface_limit_samples"].values())
        return at_limit, (at_limit == 0) == want
    if name == "max_surface_deg":
        worst = _worst(m["max_surface_deflection_deg"])
        return worst, worst is not None and worst <= want
    if name == "max_bank_deg":
        return m["max_bank_deg"], m["max_bank_deg"] is not None and m["max_bank_deg"] <= want
    raise ValueError(f"unknown expectation {name!r}")
