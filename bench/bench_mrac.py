"""Cost of one MRAC sample (DiscreteMRAC.step: control, three adaptive laws, filters) for two
and three channels, on the sampled linear GTM (two channels: elevator/rudder → θ/ψ) and on the
same model with the aileron added as a third input and φ as a third output (a §7.3 design of the
same structure; the numbers of the third channel are illustrative, its dimensions are real).

Also the `flight` configuration's whole control law on the nonlinear GTM (three channels,
interactor 2), the cost of the FCC's per-sample checkpoint, and the FCC variants' laws per sample
(chapter 3-4 continuous-time MRAC, its chapter-5 output-feedback form, the chapter-6
sensor-compensating law, chapter 8's adaptive-inverse law, chapter 9's disturbance-rejecting law
and chapter 10's two-mode law: one RK4 step of their ODEs per sample).

    .venv/bin/python bench/bench_mrac.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from ftc_aircraft import conditions
from fcc_service.ct_mrac import DISTURBANCE_REJECTION, ContinuousMRAC, ContinuousMracConfig
from fcc_service.inverse_mrac import InverseCompensatingMRAC, InverseMracConfig
from fcc_service.mrac import DiscreteMRAC, MracConfig
from fcc_service.piecewise_mrac import PiecewiseMRAC
from fcc_service.sensor_mrac import SensorCompensatingMRAC, SensorMracConfig
from plant_service import linear_gtm

from timing import summary_us      # bench/timing.py (the scripts run from bench/)


def models():
    m = linear_gtm.discrete(0, 0.02)
    C2 = np.zeros((2, 9))
    C2[0, 3] = C2[1, 8] = 1.0
    # third channel: φ driven mainly through p by an aileron-like input (rows as in (4.4.1): p is state 6)
    B3 = np.hstack([m.B, np.zeros((9, 1))])
    B3[6, 2], B3[7, 2] = 0.02, 0.0002
    C3 = np.vstack([C2, np.eye(9)[7]])
    return {"two channels (θ, ψ)": (m.A, m.B, C2), "three channels (θ, ψ, φ)": (m.A, B3, C3)}


def cost_us(A, B, C, samples: int, law=None) -> dict:
    if law is None:
        kp = conditions.high_frequency_gain(A, B, C)
        law = DiscreteMRAC(A, B, C, conditions.leading_minor_signs(kp),
                           MracConfig(a=(0.0,) * C.shape[0], gamma_fraction=0.3))
    mrac = law
    rng = np.random.default_rng(0)
    dx = rng.normal(size=(samples, A.shape[0])) * 1e-3
    r = rng.normal(size=(samples, C.shape[0])) * 1e-3
    times = []
    for k in range(samples):
        t0 = time.perf_counter()
        mrac.step(dx[k], r[k])
        times.append(time.perf_counter() - t0)
    return summary_us(times)


def flight_costs_us(samples: int, tmp_dir: str) -> dict:
    """The `flight` configuration's whole control law (FlightController.step: three channels,
    interactor 2, autothrottle) on the nonlinear GTM's operating point, and one checkpoint save."""
    from pathlib import Path

    from fcc_service import checkpoint
    from fcc_service.controller import FlightController
    from ftc_stack import scenario as scenario_mod
    from plant_service.trim import model_for, operating_point

    sc = scenario_mod.load(Path(__file__).resolve().parents[1] / "ftc_stack" / "scenarios" / "flight_gtm.toml")
    op = operating_point(model_for(sc.plant_config()))
    ctl = FlightController(op, sc.loop, sc.fcc)
    rng = np.random.default_rng(0)
    x0 = op.x0.copy()
    step_times, save_times = [], []
    path = Path(tmp_dir) / "checkpoint.pkl"
    for _ in range(samples):
        x = x0 + rng.normal(size=x0.size) * 1e-3
        t0 = time.perf_counter()
        ctl.step(x, rng.normal(size=3) * 1e-3, ctl.airspeed0_ftps)
        t1 = time.perf_counter()
        checkpoint.save(path, "bench", {"controller": ctl})
        t2 = time.perf_counter()
        step_times.append(t1 - t0)
        save_times.append(t2 - t1)
    return {name: summary_us(v) for name, v in (("flight control law, three channels, interactor 2", step_times),
                                                ("checkpoint save (pickle + atomic rename)", save_times))}


def main() -> None:
    import tempfile

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    samples = 500 if args.quick else 20000
    result = {name: cost_us(*abc, samples) for name, abc in models().items()}
    healthy = linear_gtm.continuous(0)
    A2, B2, C2 = models()["two channels (θ, ψ)"]
    result["continuous-time law (ch. 3-4), two channels, RK4 1 step"] = cost_us(
        A2, B2, C2, samples, ContinuousMRAC(healthy.A, healthy.B, C2, 0.02, [-1, 1]))
    output_feedback = ContinuousMracConfig(a=(2.0, 1.0), feedback="output", init_fraction=1.0)
    result["output-feedback law (ch. 5), two channels, ω ∈ R^21, RK4 1 step"] = cost_us(
        A2, B2, C2, samples, ContinuousMRAC(healthy.A, healthy.B, C2, 0.02, None, output_feedback))
    piecewise = PiecewiseMRAC([(healthy.A, healthy.B), (healthy.A, 1.23 * healthy.B)], C2, 0.02, output_feedback)
    result["piecewise law (ch. 10), two channels, two modes, RK4 1 step"] = cost_us(A2, B2, C2, samples, piecewise)
    disturbance = replace(DISTURBANCE_REJECTION, disturbance_freqs_radps=(0.8,))
    result["disturbance-rejecting law (ch. 9), two channels, one frequency, RK4 1 step"] = cost_us(
        A2, B2, C2, samples, ContinuousMRAC(healthy.A, healthy.B, C2, 0.02, None, disturbance))
    result["adaptive-inverse law (ch. 8), two channels, dead-zones, RK4 1 step"] = cost_us(
        A2, B2, C2, samples, InverseCompensatingMRAC(healthy.A, healthy.B, C2, 0.02, InverseMracConfig()))
    sensor = SensorMracConfig(a=(2.0, 1.0), known_signals=("theta_rad:1", "psi_rad:1"), init_fraction=1.0)
    result["sensor-compensating law (ch. 6), two channels, two biases, RK4 1 step"] = cost_us(
        A2, B2, C2, samples, SensorCompensatingMRAC(healthy.A, healthy.B, C2, 0.02, linear_gtm.STATE_NAMES, sensor))
    with tempfile.TemporaryDirectory() as tmp:
        result.update(flight_costs_us(samples // 4, tmp))
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
