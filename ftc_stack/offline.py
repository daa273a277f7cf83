"""The same cores as the services, stepped in one loop without the bus.

With `through_codec=True` every state and command goes through the MAVLink encoding the services
use (float32 fields, normalised surfaces), so the numbers equal a lockstep run over Zenoh.
Used for calibration, unit-level checks of whole scenarios, and as the benchmark's baseline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from detector_service.actuator_monitor import GROUPED_SURFACES, monitor_for, servo_commands
from detector_service.core import DamageDetector, TrimFollower
from detector_service.kinematic_bank import kinematic_bank_for
from detector_service.sensor_bank import bank_for
from fcc_service.controller import FlightController
from ftc_bus import messages
from ftc_bus.codec import Codec
from ftc_stack.scenario import Scenario
from plant_service.trim import OperatingSchedule, model_for, operating_point, plant_core_for, schedule


@dataclass
class OfflineRun:
    time_s: np.ndarray
    y: np.ndarray            # outputs C x (absolute), rad
    ym: np.ndarray           # reference outputs (absolute), rad
    e: np.ndarray            # tracking error, rad
    u: np.ndarray            # commands sent (absolute), deg
    du_commanded: np.ndarray  # Θᵀω before any limit, deg
    healthy_statistic: np.ndarray   # the detector's statistics for samples 0 … N−2 (x(k) is judged at k + 1)
    damaged_statistic: np.ndarray
    decisions: list           # (time_s, status name, onset_s)
    theta_norm: np.ndarray
    airspeed_ftps: np.ndarray
    x: np.ndarray            # the sampled state vectors as the FCC received them (STATE_ORDER)
    surfaces: dict           # input name -> positions reported in each state (held over the interval before it)
    actuator_events: list    # the actuator monitor's decisions (detector_service.actuator_monitor.ActuatorEvent)
    actuator_max_mean_deg: float   # its largest trip statistic |r̄| while every servo was healthy
    sensor_decisions: list    # the chapter-12 bank's: (time_s, isolated pattern as channel names or None, onset_s)
    sensor_explained: np.ndarray   # its max R_S per sample (the detection statistic)
    kinematic_decisions: list  # the kinematic bank's: (time_s, (channel, kind) or None, onset_s, estimate, confidence)
    effectiveness_events: list  # (time_s, surface, lost?, fraction of baseline × nominal, onset_s)
    truth: np.ndarray        # the simulator's true (phi, theta, psi, p, q, r) per sample (messages.TRUTH_FIELDS)


def run(sc: Scenario, through_codec: bool = True, detector: bool = True) -> OfflineRun:
    model = model_for(sc)
    op = operating_point(model)
    if sc.operating_points:
        op["schedule"] = schedule(sc)
    moving = OperatingSchedule(op)
    plant = plant_core_for(sc, model)
    controller = FlightController(op, sc.loop, sc.fcc)
    det = DamageDetector(op, sc.detector) if detector else None
    follower = TrimFollower(moving, sc.detector, op["x0"], det.u0) if detector else None
    monitor = monitor_for(sc, op) if detector else None
    bank = bank_for(sc.detector, op) if detector else None
    kinematic = kinematic_bank_for(sc.detector) if detector else None
    kinematic_decisions, effectiveness_events = [], []
    sensor_decisions, sensor_explained = [], []
    actuator_events = []
    codec = Codec(sc.vehicle_id, messages.COMP_PLANT) if through_codec else None
    rows = {k: [] for k in ("t", "y", "ym", "e", "u", "du", "j1", "j2", "tn", "v", "x", "held", "u_all", "truth",
                            "position")}
    decisions = []
    for k in range(sc.samples):
        state = plant.sample()
        if codec is not None:
            state = messages.decode_state_payload(codec, messages.encode_state(codec, state))
        x = state.vector()
        t_s = k * sc.period_s
        if moving.changes:            # as the FCC and detector nodes do
            x0_now, trim_now, airspeed_now = moving.at(t_s)
            controller.move_trim(x0_now, trim_now, airspeed_now)
        step = controller.step(x, sc.reference.at(k * sc.period_s), state.airspeed_ftps)
        cmd = messages.ActuatorCommand(state.time_usec, **step.commands)
        if codec is not None:
            cmd = messages.decode_actuators(codec.decode(messages.encode_actuators(codec, cmd, True)))
        u = np.array([getattr(cmd, n) for n in controller.input_names])
        if det is not None and k > 0:   # as the node: x(k−1) with the positions held after it, reported now
            x0_det, u0_det = follower.at((k - 1) * sc.period_s, det.decision)
            du_det = np.array([getattr(state, n) for n in sc.detector.inputs]) - u0_det
            out = det.step(rows["x"][-1] - x0_det, du_det)
            effectiveness_events += [((k - 1) * sc.period_s, surface, lost, fraction, onset * sc.period_s)
                                     for surface, lost, fraction, onset in out.effectiveness]
            if bank is not None:
                sd = bank.step(rows["x"][-1] - x0_det, du_det)
                sensor_explained.append(sd.explained)
                if sd.changed:
                    sensor_decisions.append(((k - 1) * sc.period_s,
                                             None if sd.biased is None else tuple(messages.STATE_ORDER[i] for i in sd.biased),
                                             None if sd.onset_sample is None else sd.onset_sample * sc.period_s))
            if kinematic is not None:
                kd = kinematic.step(rows["x"][-1], position_ned_ft=rows["position"][-1])
                if kd.changed:
                    kinematic_decisions.append(((k - 1) * sc.period_s, kd.pattern,
                                                None if kd.onset_sample is None else kd.onset_sample * sc.period_s,
                                                kd.estimate, kd.confidence))
            rows["j1"].append(out.decision.healthy_statistic)
            rows["j2"].append(out.decision.damaged_statistic)
            if out.decision.changed:
                onset = out.decision.onset_sample
                decisions.append(((k - 1) * sc.period_s, out.decision.status.name,
                                  None if onset is None else onset * sc.period_s))
        if monitor is not None and k > 0:
            actuator_events += monitor.step(servo_commands(*rows["u_all"][-1]), state.servo_deg)
        rows["u_all"].append([getattr(cmd, n) for n in GROUPED_SURFACES])
        rows["t"].append(k * sc.period_s)
        rows["y"].append(step.y)
        rows["ym"].append(step.ym)
        rows["e"].append(step.mrac.e)
        rows["u"].append(u)
        rows["du"].append(step.mrac.du)
        rows["tn"].append(controller.parameter_norms()["theta_norm"])
        rows["v"].append(state.airspeed_ftps)
        rows["x"].append(x)
        rows["position"].append((state.north_ft, state.east_ft, state.down_ft))
        rows["truth"].append(state.truth)
        rows["held"].append([getattr(state, n) for n in tuple(messages.ACTUATOR_CHANNELS)])
        plant.advance(np.array([getattr(cmd, n) for n in model.input_names]))
    a = {k: np.array(v) for k, v in rows.items()}
    surfaces = dict(zip(tuple(messages.ACTUATOR_CHANNELS), a["held"].T))
    return OfflineRun(a["t"], a["y"], a["ym"], a["e"], a["u"], a["du"], a["j1"], a["j2"], decisions, a["tn"], a["v"],
                      a["x"], surfaces, actuator_events, monitor.max_healthy_mean_deg if monitor else 0.0,
                      sensor_decisions, np.array(sensor_explained), kinematic_decisions, effectiveness_events, a["truth"])
