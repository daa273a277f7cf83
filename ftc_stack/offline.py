"""The same cores as the services, stepped in one loop without the bus.

With `through_codec=True` every state and command goes through the MAVLink encoding the services
use (float32 fields, normalised surfaces), so the numbers equal a lockstep run over Zenoh.
Used for calibration, unit-level checks of whole scenarios, and as the benchmark's baseline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from detector_service.actuator_monitor import GROUPED_SURFACES, servo_commands
from detector_service.system import DetectorSystem
from fcc_service.controller import FlightController
from ftc_bus import messages
from ftc_bus.codec import Codec
from ftc_stack.scenario import Scenario
from ftc_aircraft import air_data
from ftc_aircraft.operating_point import OperatingSchedule
from plant_service.trim import model_for, operating_point, plant_core_for, schedule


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
    output_decisions: list    # the output-sensor check's: (time_s, biased?, onset_s)
    effectiveness_events: list  # (time_s, surface, lost?, fraction of baseline × nominal, onset_s)
    truth: np.ndarray        # the simulator's true (phi, theta, psi, p, q, r) per sample (messages.TRUTH_FIELDS)
    position_ned_ft: np.ndarray   # the sensed (north, east, down) position per sample
    body_wind_ftps: np.ndarray    # the body wind the air data measure per sample (air_data.measured_wind_ftps)


def run(sc: Scenario, through_codec: bool = True, detector: bool = True) -> OfflineRun:
    plant_config = sc.plant_config()
    model = model_for(plant_config)
    op = operating_point(model, schedule(plant_config))
    moving = OperatingSchedule(op)
    plant = plant_core_for(plant_config, model)
    controller = FlightController(op, sc.loop, sc.fcc)
    system = DetectorSystem(op, sc.detector) if detector else None
    kinematic_decisions, effectiveness_events, output_decisions = [], [], []
    sensor_decisions, sensor_explained = [], []
    actuator_events = []
    codec = Codec(sc.vehicle_id, messages.COMP_PLANT) if through_codec else None
    rows = {k: [] for k in ("t", "y", "ym", "e", "u", "du", "j1", "j2", "tn", "v", "x", "held", "u_all", "truth",
                            "position", "wind")}
    decisions = []
    previous = None               # the state before this one (its air data: the interval's wind)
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
        if system is not None and k > 0:   # as the node: x(k−1) with the positions held after it, reported now
            t_prev = (k - 1) * sc.period_s
            sample = system.step(t_prev, rows["x"][-1], np.array([getattr(state, n) for n in sc.detector.inputs]),
                                 air_data.interval_wind_ftps(previous, state))
            out = sample.damage
            effectiveness_events += [(t_prev, surface, lost, fraction, onset * sc.period_s)
                                     for surface, lost, fraction, onset in out.effectiveness]
            if (sd := sample.sensor) is not None:
                sensor_explained.append(sd.explained)
                if sd.changed:
                    sensor_decisions.append((t_prev,
                                             None if sd.biased is None
                                             else tuple(messages.STATE_ORDER[i] for i in sd.biased),
                                             None if sd.onset_sample is None else sd.onset_sample * sc.period_s))
            if (od := sample.output) is not None and od.changed:
                output_decisions.append((t_prev, od.biased,
                                         None if od.onset_sample is None else od.onset_sample * sc.period_s))
            kd = system.step_kinematic(rows["x"][-1], position_ned_ft=rows["position"][-1])
            if kd is not None and kd.changed:
                kinematic_decisions.append((t_prev, kd.pattern,
                                            None if kd.onset_sample is None else kd.onset_sample * sc.period_s,
                                            kd.estimate, kd.confidence))
            rows["j1"].append(out.decision.healthy_statistic)
            rows["j2"].append(out.decision.damaged_statistic)
            if out.decision.changed:
                onset = out.decision.onset_sample
                decisions.append(((k - 1) * sc.period_s, out.decision.status.name,
                                  None if onset is None else onset * sc.period_s))
        if system is not None and system.actuators is not None and k > 0:
            actuator_events += system.step_actuators(servo_commands(*rows["u_all"][-1]), state.servo_deg)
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
        rows["wind"].append(air_data.measured_wind_ftps(state))
        previous = state
        rows["truth"].append(state.truth)
        rows["held"].append([getattr(state, n) for n in tuple(messages.ACTUATOR_CHANNELS)])
        plant.advance(np.array([getattr(cmd, n) for n in model.input_names]))
    a = {k: np.array(v) for k, v in rows.items()}
    surfaces = dict(zip(tuple(messages.ACTUATOR_CHANNELS), a["held"].T))
    return OfflineRun(a["t"], a["y"], a["ym"], a["e"], a["u"], a["du"], a["j1"], a["j2"], decisions, a["tn"], a["v"],
                      a["x"], surfaces, actuator_events,
                      system.actuators.max_healthy_mean_deg if system is not None and system.actuators else 0.0,
                      sensor_decisions, np.array(sensor_explained), kinematic_decisions, output_decisions,
                      effectiveness_events, a["truth"], a["position"], a["wind"])
