"""Can one-step innovations tested against one model per damage case see GTM damage in seconds?
A study for the detection front of issue 28 (detector_service/hypothesis_bank.py).

Flights, offline through the codec (the services' cores, ftc_stack.offline), of the campaign's
flight (campaigns/detector_gtm.toml: its FCC, reference, sensor noise and turbulence), per speed:

- calibration: nominal flights, σ = 1 ft/s turbulence seeds --calibration-seeds, σ = 3 ft/s seed
  --calibration-seed-3;
- judged on other seeds: nominal flights at σ = 1 ft/s (--test-seeds) and σ = 3 ft/s
  (--test-seed-3), and each damage case at σ = 1 ft/s (the campaign's seed) and at σ = 3 ft/s
  (--test-seed-3), onset at the campaign's 60 s.

Hypotheses: the plant's sampled model at the healthy trim, healthy and per damage case (what the
trim tool knows before the flight). σ per row: the healthy innovations' spread over the σ = 1 ft/s
calibration flights, then (--sigma-tau > 0) a running RMS of the healthy innovations that follows
the ambient turbulence. For each drift ν: h_c = --margin × the largest S_c over the calibration
flights after --settle s; then the false alarms on the test flights, and per damage case the delay
from the onset to the first alarm and the case isolated over --isolation-window s.

    .venv/bin/python bench/damage_front_study.py [--speeds "90 kt,100 kt"] [--out FILE.md] [--cache DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from detector_service import hypothesis_bank as hb
from ftc_stack import offline, provenance
from ftc_stack.calibration import nominal
from ftc_stack.campaign import spec
from plant_service.gtm_plant import DISSERTATION_ORDER, INPUT_NAMES
from plant_service.trim import model_for

sys.path.insert(0, str(Path(__file__).resolve().parent))
from detector_tradeoff import seed_list  # noqa: E402

FORCE_MOMENT_ROWS = [0, 1, 2, 4, 5, 6]      # u̇ ẇ q̇ v̇ ṙ ṗ of x = [u w q θ v r p φ ψ]
CASES = range(1, 7)


def with_turbulence(sc, sigma_ftps: float):
    """The scenario with its turbulence at σ on every axis."""
    winds = {"sigma_u_ftps": sigma_ftps, "sigma_v_ftps": sigma_ftps, "sigma_w_ftps": sigma_ftps}
    return dataclasses.replace(sc, faults=tuple(
        dataclasses.replace(f, fault=dataclasses.replace(f.fault, **winds)) if f.kind == "wind" else f
        for f in sc.faults))


def fly(job: tuple) -> dict:
    """The states and reported surfaces about the healthy trim, cached by label."""
    label, sc, cache = job
    path = cache / f"{label}.npz" if cache else None
    if path is not None and path.exists():
        return dict(np.load(path))
    run = offline.run(sc, detector=False)
    model = model_for(sc.plant_config())
    du = np.column_stack([run.surfaces[name] for name in INPUT_NAMES]) - model.u_trim
    out = {"t": run.time_s, "dx": run.x - model.trim.x[DISSERTATION_ORDER], "du": du}
    if path is not None:
        np.savez(path, **out)
    return out


def hypotheses(sc) -> list[hb.Hypothesis]:
    """Healthy, then damage cases 1-6: the sampled models at the healthy trim."""
    model = model_for(sc.plant_config())
    i = DISSERTATION_ORDER
    out = []
    for case in (0, *CASES):
        A, B, f = model.discrete_jacobians(model.trim.x, model.u_trim, case)
        out.append(hb.Hypothesis("healthy" if case == 0 else model.damage_cases[case], A[np.ix_(i, i)], B[i], f[i]))
    return out


def study(args, speed: str, pool, cache) -> list[str]:
    entries = [cs for cs in spec.load(args.campaign).scenarios if cs.entry.startswith(speed)]
    template = next(cs.scenario for cs in entries if "nominal" in cs.entry)
    damaged = {c: next(cs.scenario for cs in entries if f"(case {c})" in cs.entry) for c in CASES}
    tag = speed.replace(" ", "")

    def nominal_job(kind, seed, sigma, duration):
        sc = with_turbulence(nominal(dataclasses.replace(template, seed=seed, duration_s=duration)), sigma)
        return (f"{tag}-{kind}-sigma{sigma:g}-seed{seed}-{duration:g}s", sc, cache)

    jobs = {"calibration": [nominal_job("nominal", s, 1.0, args.duration) for s in args.calibration_seeds]
            + [nominal_job("nominal", args.calibration_seed_3, 3.0, args.duration)],
            "test": [nominal_job("nominal", s, 1.0, args.test_duration) for s in args.test_seeds]
            + [nominal_job("nominal", args.test_seed_3, 3.0, args.test_duration)]}
    cases = {}
    for c, sc in damaged.items():
        sc = dataclasses.replace(sc, duration_s=sc.damage[0].at_s + args.after_onset)
        cases[(c, 1.0)] = (f"{tag}-case{c}-sigma1-seed{sc.seed}", sc, cache)
        cases[(c, 3.0)] = (f"{tag}-case{c}-sigma3-seed{args.test_seed_3}",
                           with_turbulence(dataclasses.replace(sc, seed=args.test_seed_3), 3.0), cache)
    all_jobs = jobs["calibration"] + jobs["test"] + list(cases.values())
    flights = dict(zip([j[0] for j in all_jobs], pool.map(fly, all_jobs)))

    models = hypotheses(template)
    healthy, candidates = models[0], models[1:]
    period = template.period_s
    settle = int(round(args.settle / period))
    sigma_flights = [flights[j[0]] for j in jobs["calibration"][:len(args.calibration_seeds)]]
    sigma = np.concatenate([hb.innovations(healthy, f["dx"], f["du"], FORCE_MOMENT_ROWS)[settle:]
                            for f in sigma_flights]).std(axis=0)

    def spread(f):
        if not args.sigma_tau:
            return sigma
        r0 = hb.innovations(healthy, f["dx"], f["du"], FORCE_MOMENT_ROWS)
        return hb.running_spread(r0, sigma, args.sigma_tau / period)

    llr = {label: hb.log_likelihood_ratios(healthy, candidates, f["dx"], f["du"], spread(f), FORCE_MOMENT_ROWS)
           for label, f in flights.items()}
    test_hours = sum(len(flights[j[0]]["t"]) - settle for j in jobs["test"]) * period / 3600
    window = int(round(args.isolation_window / period))
    lines = [f"## {speed}", "",
             f"Healthy innovations' σ per row (u̇ ẇ q̇ v̇ ṙ ṗ, per sample): {np.array2string(sigma, precision=4)}"
             + (f", then their running RMS (τ = {args.sigma_tau:g} s)." if args.sigma_tau else " (fixed)."),
             f"Calibration flights: {', '.join(j[0] for j in jobs['calibration'])}; test flights: "
             f"{', '.join(j[0] for j in jobs['test'])} ({test_hours:.2f} h after settling).", "",
             "| ν | h_c (cases 1-6) | false alarms on the test flights | "
             + " | ".join(f"case {c}, σ = 1 / 3 ft/s" for c in CASES) + " |",
             "|---|---|---|" + "---|" * len(CASES)]
    for drift in args.drifts:
        peaks = np.array([hb.cusum(llr[j[0]][:, settle:], drift).max(axis=1) for j in jobs["calibration"]])
        thresholds = args.margin * np.maximum(peaks.max(axis=0), 1.0)
        alarms = []
        for j in jobs["test"]:
            statistic = hb.cusum(llr[j[0]][:, settle:], drift)
            alarms.append(0 if hb.first_alarm(statistic, thresholds) is None else 1)
        cells = []
        for c in CASES:
            cell = []
            for sigma_ftps in (1.0, 3.0):
                label, sc, _ = cases[(c, sigma_ftps)]
                onset = int(round(sc.damage[0].at_s / period))
                statistic = hb.cusum(llr[label][:, settle:], drift)
                early = hb.first_alarm(statistic[:, :onset - settle], thresholds)
                alarm = hb.first_alarm(statistic, thresholds, onset - settle)
                if alarm is None:
                    cell.append("none" + (" (false alarm before)" if early is not None else ""))
                    continue
                named = hb.isolate(llr[label][:, settle:], alarm, window) + 1
                cell.append(f"{(alarm + settle - onset + 1) * period:.2f} s → {named}"
                            + ("" if named == c else " ✗") + (" (false alarm before)" if early is not None else ""))
            cells.append(" / ".join(cell))
        lines.append(f"| {drift:g} | {np.array2string(thresholds, precision=3, separator=', ')} "
                     f"| {sum(alarms)} of {len(alarms)} flights | " + " | ".join(cells) + " |")
    return lines + [""]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--campaign",
                        default=str(Path(__file__).resolve().parent.parent / "campaigns/detector_gtm.toml"))
    parser.add_argument("--speeds", default="90 kt,100 kt")
    parser.add_argument("--calibration-seeds", type=seed_list, default="1,4")
    parser.add_argument("--calibration-seed-3", type=int, default=6)
    parser.add_argument("--test-seeds", type=seed_list, default="2,3")
    parser.add_argument("--test-seed-3", type=int, default=5)
    parser.add_argument("--duration", type=float, default=300.0, help="of each calibration flight [s]")
    parser.add_argument("--test-duration", type=float, default=600.0, help="of each nominal test flight [s]")
    parser.add_argument("--after-onset", type=float, default=20.0, help="flown after each damage onset [s]")
    parser.add_argument("--settle", type=float, default=20.0, help="statistics start after this [s]")
    parser.add_argument("--drifts", type=lambda s: [float(v) for v in s.split(",")], default="2,5")
    parser.add_argument("--margin", type=float, default=2.0)
    parser.add_argument("--sigma-tau", type=float, default=30.0,
                        help="time constant of the running σ [s] (0: σ fixed at the calibration's)")
    parser.add_argument("--isolation-window", type=float, default=1.0, help="[s]")
    parser.add_argument("--cache", default="", help="directory keeping each flight")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--out", default="", help="write the report here (markdown)")
    args = parser.parse_args()
    cache = Path(args.cache) if args.cache else None
    if cache:
        cache.mkdir(parents=True, exist_ok=True)
    made = provenance.made_by(" ".join(["bench/damage_front_study.py", *sys.argv[1:]]))
    lines = ["# Damage front study: innovations against one model per damage case", "",
             f"Made by `{made['command']}` at {made['commit']} on {made['date']} (the method: "
             "detector_service/hypothesis_bank.py; the flights: the script's docstring). A cell: delay "
             "from the onset to the first alarm → the case isolated (✗: not the flown one).", ""]
    with ProcessPoolExecutor(args.jobs) as pool:
        for speed in (s.strip() for s in args.speeds.split(",") if s.strip()):
            lines += study(args, speed, pool, cache)
    text = "\n".join(lines)
    print(text)
    if args.out:
        Path(args.out).write_text(re.sub(r"\n{3,}", "\n\n", text).rstrip() + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
