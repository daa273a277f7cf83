"""Cost of one MRAC sample (DiscreteMRAC.step: control, three adaptive laws, filters) for two
and three channels, on the sampled linear GTM (two channels: elevator/rudder → θ/ψ) and on the
same model with the aileron added as a third input and φ as a third output (a §7.3 design of the
same structure; the numbers of the third channel are illustrative, its dimensions are real).

    .venv/bin/python bench/bench_mrac.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from fcc_service import design
from fcc_service.mrac import DiscreteMRAC, MracConfig
from plant_service import linear_gtm


def models():
    m = linear_gtm.discrete(0, 0.02)
    C2 = np.zeros((2, 9))
    C2[0, 3] = C2[1, 8] = 1.0
    # third channel: φ driven mainly through p by an aileron-like input (rows as in (4.4.1): p is state 6)
    B3 = np.hstack([m.B, np.zeros((9, 1))])
    B3[6, 2], B3[7, 2] = 0.02, 0.0002
    C3 = np.vstack([C2, np.eye(9)[7]])
    return {"two channels (θ, ψ)": (m.A, m.B, C2), "three channels (θ, ψ, φ)": (m.A, B3, C3)}


def cost_us(A, B, C, samples: int) -> dict:
    kp = design.high_frequency_gain(A, B, C)
    mrac = DiscreteMRAC(A, B, C, design.leading_minor_signs(kp),
                        MracConfig(a=(0.0,) * C.shape[0], gamma_fraction=0.3))
    rng = np.random.default_rng(0)
    dx = rng.normal(size=(samples, A.shape[0])) * 1e-3
    r = rng.normal(size=(samples, C.shape[0])) * 1e-3
    times = []
    for k in range(samples):
        t0 = time.perf_counter()
        mrac.step(dx[k], r[k])
        times.append(time.perf_counter() - t0)
    us = np.array(times[samples // 10:]) * 1e6
    return {"median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    samples = 500 if args.quick else 20000
    result = {name: cost_us(*abc, samples) for name, abc in models().items()}
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
