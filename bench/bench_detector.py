"""Cost of one detector sample, per part of the bank: the chapter-11 damage detector
(DamageDetector.step: conditioning high-pass, the healthy and the fully coupled §11.3.2 models with
their adaptive laws, the decision statistics and, where configured, the effectiveness monitor's
least squares every 0.3 s), the actuator monitor (servo model and, while a servo
is suspect or failed, the four pattern models) and the chapter-12 sensor bank, for the shipped
linear scenario (two inputs), the GTM detection scenario (four inputs, coupling CUSUM, eight servos;
the kinematic sensor bank without and with the navigation rows) and the §12.3 scenario (sensor
bank of 4 patterns over the 9-state model, least squares; the §12.2.2.2 output-sensor check).

    .venv/bin/python bench/bench_detector.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from detector_service.actuator_monitor import monitor_for
from detector_service.core import DamageDetector
from detector_service.kinematic_bank import kinematic_bank_for
from detector_service.output_sensor import output_check_for
from detector_service.sensor_bank import bank_for
from ftc_bus.messages import MONITORED_SERVOS
from ftc_stack import scenario as scenario_mod
from plant_service.trim import model_for, operating_point

from timing import summary_us      # bench/timing.py (the scripts run from bench/)

SCENARIOS = {"linear, 2 inputs (case1_linear.toml)": "case1_linear.toml",
             "GTM, 4 inputs, coupling CUSUM, actuator monitor (detect_gtm.toml)": "detect_gtm.toml",
             "linear, sensor bank of 4 patterns (sensor_12_3_linear.toml)": "sensor_12_3_linear.toml"}


def timed(step, samples: int) -> dict:
    times = []
    for k in range(samples):
        t0 = time.perf_counter()
        step(k)
        times.append(time.perf_counter() - t0)
    return summary_us(times)


def cost_us(file_name: str, samples: int) -> dict:
    sc = scenario_mod.load(Path(scenario_mod.DEFAULT_SCENARIO).with_name(file_name))
    op = operating_point(model_for(sc.plant_config()))
    rng = np.random.default_rng(0)
    dx = rng.normal(size=(samples, 9)) * np.asarray(sc.detector.state_scale)
    du = rng.normal(size=(samples, len(sc.detector.inputs))) * np.asarray(sc.detector.input_scale)
    det = DamageDetector(op, sc.detector)
    out = {"damage detector": timed(lambda k: det.step(dx[k], du[k]), samples)}
    monitor = monitor_for(op, sc.detector)
    if monitor is not None:
        commands = monitor.trim_command + rng.normal(size=(samples, len(monitor.trim_command)))
        positions = rng.normal(size=(samples, len(MONITORED_SERVOS)))       # far off: every servo suspect, then failed
        out["actuator monitor, healthy"] = timed(lambda k: monitor.step(commands[k], None), samples)
        out["actuator monitor, every servo watched"] = timed(lambda k: monitor.step(commands[k], positions[k]), samples)
    bank = bank_for(sc.detector, op)
    if bank is not None:
        out[f"sensor bank, {len(bank.models)} models"] = timed(lambda k: bank.step(dx[k], du[k]), samples)
    output = output_check_for(sc.detector)
    if output is not None:
        check, channel, columns = output
        out[f"output-sensor check, order {check.cfg.order}"] = timed(
            lambda k: check.step(dx[k, channel], du[k, list(columns)]), samples)
    kinematic = kinematic_bank_for(sc.detector)
    if kinematic is not None:
        x = op.x0 + dx
        positions = np.cumsum(rng.normal(size=(samples, 3)), axis=0)
        out["kinematic bank, 9 patterns"] = timed(lambda k: kinematic.step(x[k]), samples)
        kinematic = kinematic_bank_for(sc.detector)
        out["kinematic bank, 9 patterns + navigation rows"] = timed(
            lambda k: kinematic.step(x[k], position_ned_ft=positions[k]), samples)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a short run (smoke test)")
    samples = 300 if parser.parse_args().quick else 5000
    print(json.dumps({name: cost_us(f, samples) for name, f in SCENARIOS.items()}, indent=1))


if __name__ == "__main__":
    main()
