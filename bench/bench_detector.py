"""Cost of one detector sample (DamageDetector.step: conditioning high-pass, the healthy and the
fully coupled §11.3.2 models with their adaptive laws, the decision statistics) for the shipped
linear scenario (two inputs) and the GTM detection scenario (four inputs, coupling CUSUM).

    .venv/bin/python bench/bench_detector.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from detector_service.core import DamageDetector
from ftc_stack import scenario as scenario_mod
from plant_service.trim import model_for, operating_point

from timing import summary_us      # bench/timing.py (the scripts run from bench/)

SCENARIOS = {"linear, 2 inputs (case1_linear.toml)": "case1_linear.toml",
             "GTM, 4 inputs, coupling CUSUM (detect_gtm.toml)": "detect_gtm.toml"}


def cost_us(file_name: str, samples: int) -> dict:
    sc = scenario_mod.load(Path(scenario_mod.DEFAULT_SCENARIO).with_name(file_name))
    det = DamageDetector(operating_point(model_for(sc)), sc.detector)
    rng = np.random.default_rng(0)
    dx = rng.normal(size=(samples, 9)) * np.asarray(sc.detector.state_scale)
    du = rng.normal(size=(samples, len(sc.detector.inputs))) * np.asarray(sc.detector.input_scale)
    times = []
    for k in range(samples):
        t0 = time.perf_counter()
        det.step(dx[k], du[k])
        times.append(time.perf_counter() - t0)
    return summary_us(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a short run (smoke test)")
    samples = 500 if parser.parse_args().quick else 20000
    print(json.dumps({name: cost_us(f, samples) for name, f in SCENARIOS.items()}, indent=1))


if __name__ == "__main__":
    main()
