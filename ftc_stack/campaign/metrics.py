"""Scenario metrics and expectation checks (pure: arrays and dicts in, numbers out).

Inputs are what the ground station recorded from the bus (telemetry.npz, summary.json), the
operating-point file (trim, surface limits) and the scenario (fault onsets). Angles in deg.
"""

from __future__ import annotations

import math

import numpy as np

from ftc_bus import dialect
from ftc_bus import messages
from ftc_bus.messages import component_name
from ftc_aircraft.conditions import output_matrix
from ftc_stack.campaign.spec import Expectation

FTPS_PER_KT = 1.6878098571
# the FCC's outputs 1, 2, 3 (θ-like, ψ-like, φ-like; a channel the FCC does not have is absent)
OUTPUTS = {"theta": "tracking/e_theta_deg", "psi": "tracking/e_psi_deg", "phi": "tracking/e_phi_deg"}
# the reference-model outputs (absolute) beside them, to score the simulator's true outputs against
REFERENCES = {"theta": "outputs/theta_ref_deg", "psi": "outputs/psi_ref_deg", "phi": "outputs/phi_ref_deg"}
# the simulator's truth as the ground station records it (recorder.TRUTH_SERIES), deg and deg/s
TRUTH = {"phi_rad": "truth/phi_deg", "theta_rad": "truth/theta_deg", "psi_rad": "truth/psi_deg",
         "p_radps": "truth/p_degps", "q_radps": "truth/q_degps", "r_radps": "truth/r_degps"}
SURFACES = {"elevator": ("surfaces/elevator_deg", "elevator_deg"), "aileron": ("surfaces/aileron_deg", "aileron_deg"),
            "rudder": ("surfaces/rudder_deg", "rudder_deg")}
LAST_WINDOW_S = 60.0
AT_LIMIT_DEG = 1e-3
_M = dialect.load()
FAULT_KINDS = dialect.enum_names("FTC_FAULT_KIND")
FAULT_PATTERNS = dialect.enum_names("FTC_FAULT_PATTERN")
ALERT_RAISED = _M.FTC_ALERT_STATE_RAISED
UNISOLATED = _M.FTC_FAULT_PATTERN_UNISOLATED


def _series(tel: dict, entity: str) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(tel.get(f"{entity}/t", [])), np.asarray(tel.get(f"{entity}/v", []))


def _rms(v: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(v ** 2))) if v.size else None


def _peak(v: np.ndarray) -> float | None:
    return float(np.max(np.abs(v))) if v.size else None


def first_onset_s(scenario) -> float | None:
    """The first damage or fault onset; a wind that blows from t = 0 is the flight's ambient
    turbulence, not a fault (a gust later in the run is one)."""
    onsets = fault_onsets_s(scenario)
    return onsets[0] if onsets else None


def fault_onsets_s(scenario) -> list[float]:
    """Every damage and fault onset in time order (ambient wind from t = 0 is not one)."""
    return sorted([d.at_s for d in scenario.damage] + [e.at_s for e in scenario.faults
                                                       if not (e.kind == "wind" and e.at_s == 0.0)])


def compute(scenario, telemetry: dict, summary: dict, op: dict, servo_names=(), sensor_channels=()) -> dict:
    onset = first_onset_s(scenario)
    m: dict = {"fault_onsets_s": fault_onsets_s(scenario),
               "finished": summary.get("run_state") == "finished",
               "samples_recorded": summary.get("samples_received", 0),
               "samples_missed": summary.get("samples_missed", 0),
               "first_fault_s": onset}
    tracking = {key: {} for key in ("tracking_rms_deg", "tracking_rms_before_fault_deg", "tracking_rms_after_fault_deg",
                                    "tracking_rms_last_60s_deg", "max_tracking_error_deg",
                                    "peak_transient_after_fault_deg")}
    for name, entity in OUTPUTS.items():
        t, e = _series(telemetry, entity)
        if not t.size and name == "phi":
            continue                                   # a two-channel FCC
        after = t >= (onset if onset is not None else math.inf)
        for key, values in (("tracking_rms_deg", e), ("tracking_rms_before_fault_deg", e[~after]),
                            ("tracking_rms_after_fault_deg", e[t >= (onset or 0.0)]),
                            ("tracking_rms_last_60s_deg", e[t >= t[-1] - LAST_WINDOW_S] if t.size else e)):
            tracking[key][name] = _rms(values)
        tracking["max_tracking_error_deg"][name] = _peak(e)
        tracking["peak_transient_after_fault_deg"][name] = _peak(e[after])
    m.update(tracking)
    m.update(true_tracking(scenario, telemetry, op, onset))
    trim = {**op.get("trim_command", {}), **dict(zip(op["input_names"], op["u0"]))}
    limits = op["design"].get("surface_limits_deg", {})
    surface = {key: {} for key in ("max_surface_deflection_deg", "surface_limit_samples", "peak_surface_rate_degps",
                                   "rms_surface_rate_degps", "command_tv_per_s_deg")}
    for name, (entity, input_name) in SURFACES.items():
        t, u = _series(telemetry, entity)
        if not u.size:
            continue
        lo, hi = limits.get(input_name, (-math.inf, math.inf))
        rate = np.diff(u) / np.diff(t) if u.size > 1 else np.zeros(0)
        duration = float(t[-1] - t[0]) if u.size > 1 else 0.0
        surface["max_surface_deflection_deg"][name] = _peak(u - trim.get(input_name, 0.0))
        surface["surface_limit_samples"][name] = int(np.sum((u <= lo + AT_LIMIT_DEG) | (u >= hi - AT_LIMIT_DEG)))
        surface["peak_surface_rate_degps"][name] = _peak(rate)
        surface["rms_surface_rate_degps"][name] = _rms(rate)
        surface["command_tv_per_s_deg"][name] = float(np.abs(np.diff(u)).sum() / duration) if duration else None
    m.update(surface)
    _, phi = _series(telemetry, "attitude/phi_deg")
    _, vt = _series(telemetry, "airspeed_ftps")
    _, theta_norm = _series(telemetry, "fcc/theta_norm")
    v0 = float(np.linalg.norm([op["x0"][op["state_names"].index(n)] for n in ("u_b_ftps", "v_b_ftps", "w_b_ftps")])) \
        if "state_names" in op else None
    m.update(max_bank_deg=_peak(phi),
             airspeed_kts_min=float(vt.min() / FTPS_PER_KT) if vt.size else None,
             airspeed_kts_max=float(vt.max() / FTPS_PER_KT) if vt.size else None,
             max_airspeed_deviation_kts=float(np.max(np.abs(vt - v0)) / FTPS_PER_KT) if vt.size and v0 else None,
             theta_norm_final=float(theta_norm[-1]) if theta_norm.size else None)
    m.update(_alerts(summary.get("alerts", []), onset, servo_names, sensor_channels))
    return m


def true_tracking(scenario, telemetry: dict, op: dict, onset: float | None) -> dict:
    """RMS of (true output − reference model) after the fault and over the last 60 s [deg], from the
    simulator's truth: what a sensor fault hides from the FCC's own error (it tracks its sensors).
    Empty when the flight has no truth or an output uses a state the truth does not carry."""
    if "state_names" not in op:
        return {}
    outputs = scenario.loop.outputs
    C = output_matrix("; ".join(outputs), op["state_names"]) if outputs else np.asarray(op["C"], dtype=float)
    truth_columns = [op["state_names"].index(n) for n in messages.TRUTH_FIELDS]
    if np.any(np.delete(C, truth_columns, axis=1)):
        return {}
    t, truth = _series(telemetry, TRUTH["theta_rad"])
    if not t.size:
        return {}
    truth = np.array([np.interp(t, *_series(telemetry, TRUTH[n])) for n in messages.TRUTH_FIELDS])   # deg, deg/s
    true_y = C[:, truth_columns] @ truth
    result = {"true_tracking_rms_after_fault_deg": {}, "true_tracking_rms_last_60s_deg": {}}
    for i, name in enumerate(list(OUTPUTS)[:C.shape[0]]):
        t_ref, ym = _series(telemetry, REFERENCES[name])
        common, in_truth, in_ref = np.intersect1d(t, t_ref, return_indices=True)
        e = true_y[i, in_truth] - ym[in_ref]
        if np.count_nonzero(C[i]) == 1 and op["state_names"][int(np.flatnonzero(C[i])[0])].endswith("_rad"):
            e = (e + 180.0) % 360.0 - 180.0            # an attitude angle: as the sensors' quaternion reads it
        result["true_tracking_rms_after_fault_deg"][name] = _rms(e[common >= (onset or 0.0)])
        result["true_tracking_rms_last_60s_deg"][name] = _rms(e[common >= common[-1] - LAST_WINDOW_S]) \
            if common.size else None
    return result


def _alerts(alerts: list, onset: float | None, servo_names, sensor_channels) -> dict:
    detector = [a for a in alerts if str(a.get("source", "")).startswith("detector")
                and a.get("state") == ALERT_RAISED]
    other = [a for a in alerts if not str(a.get("source", "")).startswith("detector")]
    before = [a for a in detector if onset is None or a["time_s"] < onset]
    after = [a for a in detector if onset is not None and a["time_s"] >= onset]
    first = after[0] if after else None
    # an UNISOLATED alert says that a fault is certain, not which: isolation is the first alert that
    # names one (else the first alert: its kind, "/UNISOLATED")
    naming = next((a for a in after if int(a.get("pattern", 0)) != UNISOLATED), None)
    isolated = None if first is None else _label(naming or first, servo_names, sensor_channels)
    return {"detector_alerts": len(detector), "false_alarms": len(before),
            "detection_time_s": None if first is None else first["time_s"],
            "detection_delay_s": None if first is None else first["time_s"] - onset,
            "onset_estimate_s": None if first is None else first.get("onset_s"),
            "isolated": isolated, "isolation_delay_s": None if naming is None else naming["time_s"] - onset,
            "named_alerts": [[a["time_s"], _label(a, servo_names, sensor_channels)] for a in after
                             if int(a.get("pattern", 0)) != UNISOLATED],
            "other_alerts": [f"{a['source']}: {a['text']}" for a in other]}


def _label(alert: dict, servo_names, sensor_channels) -> str:
    """KIND[/component][/PATTERN] of an alert: "ACTUATOR/ELLOB/LOCK_IN_PLACE", "DAMAGE"."""
    kind = FAULT_KINDS.get(alert.get("kind"), str(alert.get("kind")))
    component = component_name(kind, int(alert.get("component", 0)), servo_names, sensor_channels)
    pattern = int(alert.get("pattern", 0))
    return "/".join([kind] + ([component] if component else [])
                    + ([FAULT_PATTERNS.get(pattern, str(pattern))] if pattern else []))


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


def _names(label: str, want: str) -> bool:
    """The alert label names the wanted fault (it, or it more specifically)."""
    return label == want or label.startswith(want + "/")


def _each_fault_isolated(want, onsets: list, named: list) -> tuple[list, bool]:
    """Per expected fault: [the label of the first new naming after its onset, its delay [s]] (see
    spec.EXPECTATIONS); passed when every one names its fault in time."""
    found, passed, earlier = [], len(want) == len(onsets), []
    for (label, within_s), onset in zip(want, onsets):
        new = [(t, got) for t, got in named if t >= onset
               and not any(_names(got, k) or _names(k, got) for k in earlier)   # a fault already known
               and not (got != label and _names(label, got))]                   # this one, less specific
        earlier.append(label)
        if not new:
            found.append([None, None])
            passed = False
            continue
        t, got = new[0]
        found.append([got, round(t - onset, 3)])
        passed = passed and _names(got, label) and t - onset <= within_s
    return found, passed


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
        return got, got is not None and _names(got, want)
    if name == "each_fault_isolated":
        return _each_fault_isolated(want, m["fault_onsets_s"], m["named_alerts"])
    if name in ("tracking_rms_deg", "tracking_rms_after_fault_deg", "max_tracking_error_deg",
                "tracking_rms_last_60s_deg"):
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
    if name == "max_command_tv_per_s":
        worst = _worst(m["command_tv_per_s_deg"])
        return worst, worst is not None and worst <= want
    if name == "airspeed_within_kts":
        dev = m["max_airspeed_deviation_kts"]
        return dev, dev is not None and dev <= want
    raise ValueError(f"unknown expectation {name!r}")
