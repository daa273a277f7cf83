"""False alarms against detection delay of the coupling CUSUM (decision layer of the detector issue).

One calibration flight's maximum × 2 gave 1 false alarm per hour (README, "Damage detection on the
realistic GTM"): the nominal CUSUM is heavy-tailed across noise and turbulence realizations. This
study measures what a threshold calibrated over several realizations costs in delay, and whether a
larger drift ν buys the margin more cheaply than a larger η1:

1. fly, offline through the codec (ftc_stack/calibration.signals: the pairs the node sees), the
   campaign's nominal flight of one speed for each calibration and test seed, and its damage cases;
2. run both §11.3.2 models over each flight once, keeping the scaled residuals S em1, S em2;
3. replay the node's decision layer (detector_service/decision.py, as configured by the campaign)
   for each drift ν: η1 = margin × the largest g over the calibration flights, η2 = margin × the
   largest J2 there; count the decisions on the test flights (false alarms) and the delay of the
   first DAMAGE after each damage onset.

    .venv/bin/python bench/detector_tradeoff.py --speed "90 kt" --calibration-seeds 1,4,5,6 \\
        --test-seeds 2,3,7-20 --duration 600 [--drifts 0.02,0.05,0.1] [--cache runs/tradeoff]

The flights take most of the time (≈ 12 ms per sample: the GTM plant); --cache keeps each flight's
residuals so that other drifts and margins replay in seconds.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from detector_service.core import decision_config
from detector_service.decision import DamageDecision, Status
from detector_service.system import DetectorSystem
from ftc_stack.calibration import flight, nominal
from ftc_stack.campaign import spec
from ftc_stack.tradeoff import seed_list
from plant_service.trim import model_for, operating_point

UNBOUNDED = float("inf")


def residuals(sc) -> np.ndarray:
    """(samples, 2, states): S em1 and S em2 of the flight, thresholds off."""
    op = operating_point(model_for(sc.plant_config()))
    cfg = sc.detector.with_settings(damage={"healthy_threshold": UNBOUNDED, "damaged_threshold": UNBOUNDED},
                                    effectiveness={"ratio": ()}, sensor_bank={"channels": ()},
                                    output_sensor={"channel": ""},
                                    kinematic={"window_s": 0.0})     # the damage detector's residuals alone
    system = DetectorSystem(op, cfg)
    scale = system.damage.state_scale
    return np.array([(sample.damage.healthy_residual / scale, sample.damage.damaged_residual / scale)
                     for sample, _kinematic in flight(sc).run(system)])


def cached_residuals(job: tuple) -> np.ndarray:
    label, sc, cache = job
    path = cache / f"{label}.npy" if cache else None
    if path is not None and path.exists():
        return np.load(path)
    r = residuals(sc)
    if path is not None:
        np.save(path, r)
    return r


def replay(r: np.ndarray, detector_cfg, drift: float, eta1: float, eta2: float) -> tuple[list, np.ndarray]:
    """The decisions (sample, status) of the node's decision layer on recorded residuals, and the
    statistics (g or J1, J2) per sample."""
    decision = DamageDecision(dataclasses.replace(decision_config(detector_cfg), coupling_drift=drift,
                                                  healthy_threshold=eta1, damaged_threshold=eta2))
    changes, stats = [], []
    for k, (s1, s2) in enumerate(r):
        d = decision.step(s1, s2)
        stats.append((d.healthy_statistic, d.damaged_statistic))
        if d.changed:
            changes.append((k, d.status))
    return changes, np.array(stats)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--campaign",
                        default=str(Path(__file__).resolve().parent.parent / "campaigns/detector_gtm.toml"))
    parser.add_argument("--speed", default="90 kt", help="prefix of the campaign entries flown ('90 kt')")
    parser.add_argument("--calibration-seeds", type=seed_list, default="1,4,5,6")
    parser.add_argument("--test-seeds", type=seed_list, default="2,3,7-20",
                        help="comma-separated seeds or ranges (the shipped ν's evidence)")
    parser.add_argument("--duration", type=float, default=600.0, help="of each nominal flight [s]")
    parser.add_argument("--cases", default="2,3,4,6", help="damage cases flown (the coupling ones)")
    parser.add_argument("--drifts", default="0.02,0.05,0.1,0.2")
    parser.add_argument("--margin", type=float, default=2.0)
    parser.add_argument("--cache", default="", help="directory keeping each flight's residuals")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()

    entries = [cs for cs in spec.load(args.campaign).scenarios if cs.entry.startswith(args.speed)]
    template = next(cs.scenario for cs in entries if "nominal" in cs.entry)
    cases = [int(c) for c in args.cases.split(",") if c]
    damaged = {c: next(cs.scenario for cs in entries if f"(case {c})" in cs.entry) for c in cases}
    seeds = {"calibration": args.calibration_seeds, "test": args.test_seeds}
    cache = Path(args.cache) if args.cache else None
    if cache:
        cache.mkdir(parents=True, exist_ok=True)
    tag = args.speed.replace(" ", "")
    jobs = [(f"{tag}-nominal-seed{s}-{args.duration:g}s", nominal(dataclasses.replace(
        template, seed=s, duration_s=args.duration)), cache) for s in seeds["calibration"] + seeds["test"]]
    case_label = {c: f"{tag}-case{c}-seed{sc.seed}-{sc.duration_s:g}s" for c, sc in damaged.items()}
    jobs += [(case_label[c], sc, cache) for c, sc in damaged.items()]
    with ProcessPoolExecutor(args.jobs) as pool:
        flights = dict(zip([j[0] for j in jobs], pool.map(cached_residuals, jobs)))

    cfg = template.detector
    period = cfg.period_s
    settle = int(round(cfg.damage.settle_s / period))
    n_cal = len(seeds["calibration"])
    nominal_runs = list(flights.values())[:n_cal + len(seeds["test"])]
    test_hours = len(seeds["test"]) * (args.duration - cfg.damage.settle_s) / 3600
    print(f"# {args.speed}: calibration seeds {seeds['calibration']}, test seeds {seeds['test']}, "
          f"{args.duration:g} s each; margin {args.margin:g}; damage cases {cases} at "
          f"{[damaged[c].damage[0].at_s for c in cases]} s")
    print("| ν | η1 | η2 | false alarms on test flights (per hour) | largest test g / η1 | "
          + " | ".join(f"case {c} delay" for c in cases) + " |")
    print("|---|---|---|---|---|" + "---|" * len(cases))
    for drift in [float(v) for v in args.drifts.split(",")]:
        peaks = np.array([replay(r, cfg, drift, UNBOUNDED, UNBOUNDED)[1][settle:].max(axis=0)
                          for r in nominal_runs[:n_cal]])
        eta1, eta2 = args.margin * peaks.max(axis=0)
        # a decision and its clearing are two changes: count the raisings
        alarms = sum(1 for r in nominal_runs[n_cal:] for _k, st in replay(r, cfg, drift, eta1, eta2)[0]
                     if st != Status.HEALTHY)
        test_peak = max(replay(r, cfg, drift, UNBOUNDED, UNBOUNDED)[1][settle:, 0].max() for r in nominal_runs[n_cal:])
        delays = []
        for c in cases:
            onset = damaged[c].damage[0].at_s
            changes = replay(flights[case_label[c]], cfg, drift, eta1, eta2)[0]
            early = [k for k, st in changes if st != Status.HEALTHY and k * period < onset]
            after = [(k * period - onset, st) for k, st in changes if st != Status.HEALTHY and k * period >= onset]
            first = next((t for t, st in after if st == Status.DAMAGED), None)
            delays.append(("false alarm before onset; " if early else "")
                          + ("not detected" if first is None else f"{first:.1f} s")
                          + (f" (DISTURBANCE at {after[0][0]:.1f} s)"
                             if after and after[0][1] == Status.DISTURBANCE else ""))
        print(f"| {drift:g} | {eta1:.4g} | {eta2:.4g} | {alarms} ({alarms / test_hours:.2g}) "
              f"| {test_peak / eta1:.2f} | " + " | ".join(delays) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
