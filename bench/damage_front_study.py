"""How the damage front (detector_service/hypothesis_bank.py) trades its air data (the measured
gust predicted or not), its whitening order p and its drift ν: delay and isolation of every GTM
damage case against false alarms, offline through the codec (the services' cores) on the
campaign's flight (campaigns/detector_gtm.toml: the shipped FCC, its reference, sensor noise and
turbulence), per speed:

- the noise: the healthy innovations' spread without turbulence and at σ = 1 ft/s, with the air
  data and without, and their correlation from one sample to the next (the first calibration
  seed, thresholds off);
- calibration (ftc_stack.calibration.front_calibration, what `ftc calibrate --turbulence 1,3`
  does): nominal flights of --calibration-seeds, each at σ = 1 and 3 ft/s turbulence;
- judged on other seeds: nominal flights at σ = 1 ft/s (--test-seeds) and σ = 3 ft/s
  (--test-seed-3), and each damage case at σ = 1 ft/s (the campaign's seed) and at σ = 3 ft/s
  (--test-seed-3), onset at the campaign's 60 s.

A cell: the delay from the onset to the front's alarm → the case it declared an isolation window
later (✗: not the flown one).

    .venv/bin/python bench/damage_front_study.py [--speeds "90 kt,100 kt"] [--air-data 0,1] [--noise-only]
        [--out FILE.md] [--cache DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import pickle
import re
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from detector_service import hypothesis_bank as hb
from ftc_stack import provenance
from ftc_stack.calibration import flight as fly_offline, front_calibration, nominal, with_turbulence
from ftc_stack.campaign import spec
from ftc_stack.tradeoff import seed_list
from plant_service.trim import model_for, operating_point

CASES = range(1, 7)


def fly(job: tuple):
    """The flight as the detector sees it (calibration.NominalFlight), cached by label."""
    label, sc, cache = job
    path = cache / f"{label}.pickle" if cache else None
    if path is not None and path.exists():
        return pickle.loads(path.read_bytes())
    out = fly_offline(sc)
    if path is not None:
        path.write_bytes(pickle.dumps(out))
    return out


def judge(op, cfg, flight, onset: int | None = None) -> tuple[int | None, int | None, int | None]:
    """(first alarm before the onset, first alarm at or after it, the case declared) of one flight."""
    front = hb.front_for(op, cfg.front, tuple(cfg.inputs), cfg.period_s)
    assert front is not None
    early = alarm = None
    for k, step in enumerate(flight.front_steps(op, cfg.inputs)):
        d = front.step(*step)
        if d.alarm_raised:
            if onset is None or k < onset:
                early = k
                break
            alarm = k
        if d.changed:
            return early, alarm, d.declared.case
    return early, alarm, None


def noise(op, cfg, still, turbulent) -> list[str]:
    """The healthy innovations r_0 − m (not whitened) of a flight without turbulence and of one at
    σ = 1 ft/s, with the air data's wind predicted and without: spread per row, and the correlation
    of consecutive samples."""
    settle = cfg.samples(cfg.front.settle_s)
    lines = ["The healthy innovations (r_0 less its running mean, not whitened) per row u̇ ẇ q̇ v̇ ṙ ṗ:", "",
             "| turbulence | air data | RMS | correlation of consecutive samples |", "|---|---|---|---|"]
    for label, flight, air in (("none", still, False), ("σ = 1 ft/s", turbulent, False),
                               ("none", still, True), ("σ = 1 ft/s", turbulent, True)):
        settings = dataclasses.replace(cfg.front, thresholds=(float("inf"),) * len(op.damage_models),
                                       sigma=(1.0,) * 6, whitening=(), air_data=air)
        front = hb.DamageFront(hb.hypotheses(op, tuple(cfg.inputs), air_data=air), settings, cfg.period_s,
                               op.state_names)
        r = []
        for k, step in enumerate(flight.front_steps(op, cfg.inputs)):
            front.step(*step)
            if k >= settle:
                r.append(front.centred.copy())
        r = np.array(r)
        lag1 = [np.corrcoef(r[1:, j], r[:-1, j])[0, 1] for j in range(r.shape[1])]
        rms = ", ".join(f"{v:.3g}" for v in np.sqrt(np.mean(r ** 2, axis=0)))
        lines.append(f"| {label} | {'yes' if air else 'no'} | {rms} | {', '.join(f'{v:.2f}' for v in lag1)} |")
    return lines + [""]


def study(args, speed: str, pool, cache) -> list[str]:
    entries = [cs for cs in spec.load(args.campaign).scenarios if cs.entry.startswith(speed)]
    template = next(cs.scenario for cs in entries if "nominal" in cs.entry)
    damaged = {c: next(cs.scenario for cs in entries if f"(case {c})" in cs.entry) for c in CASES}
    tag = speed.replace(" ", "")

    def nominal_job(kind, seed, sigma, duration):
        sc = with_turbulence(nominal(dataclasses.replace(template, seed=seed, duration_s=duration)), sigma)
        return (f"{tag}-{kind}-sigma{sigma:g}-seed{seed}-{duration:g}s", sc, cache)

    calibration = [[nominal_job("nominal", s, sigma, args.duration) for s in args.calibration_seeds]
                   for sigma in (1.0, 3.0)]
    still = nominal_job("nominal", args.calibration_seeds[0], 0.0, args.duration)
    test = [nominal_job("nominal", s, 1.0, args.test_duration) for s in args.test_seeds] \
        + [nominal_job("nominal", args.test_seed_3, 3.0, args.test_duration)]
    cases = {}
    for c, sc in damaged.items():
        sc = dataclasses.replace(sc, duration_s=sc.damage[0].at_s + args.after_onset)
        cases[(c, 1.0)] = (f"{tag}-case{c}-sigma1-seed{sc.seed}", sc, cache)
        cases[(c, 3.0)] = (f"{tag}-case{c}-sigma3-seed{args.test_seed_3}",
                           with_turbulence(dataclasses.replace(sc, seed=args.test_seed_3), 3.0), cache)
    op = operating_point(model_for(template.plant_config()))
    if args.noise_only:
        pair = [still, calibration[0][0]]
        flown = list(pool.map(fly, pair))
        return [f"## {speed}", "", *noise(op, template.detector, *flown)]
    jobs = [*calibration[0], *calibration[1], still, *test, *cases.values()]
    flights = dict(zip([j[0] for j in jobs], pool.map(fly, jobs)))
    period = template.period_s
    test_hours = sum(len(flights[j[0]].x) * period for j in test) / 3600
    lines = [f"## {speed}", "", *noise(op, template.detector, flights[still[0]], flights[calibration[0][0][0]]),
             f"Calibration flights: {', '.join(j[0] for level in calibration for j in level)}; test flights: "
             f"{', '.join(j[0] for j in test)} ({test_hours:.2f} h).", "",
             "| air data | p | ν | isolation | window [s] | σ per row (u̇ ẇ q̇ v̇ ṙ ṗ) | h_c (cases 1-6) "
             "| false alarms on the test flights | " + " | ".join(f"case {c}, σ = 1 / 3 ft/s" for c in CASES) + " |",
             "|---|---|---|---|---|---|---|---|" + "---|" * len(CASES)]
    for air, order, drift, isolation, window in ((a, p, d, i, w) for a in args.air_data for p in args.whiten_orders
                                                 for d in args.drifts for i in args.isolations
                                                 for w in args.isolation_windows):
        cfg = template.detector
        cfg = dataclasses.replace(cfg, front=dataclasses.replace(
            cfg.front, drift=drift, sigma_tau_s=args.sigma_tau, isolation_s=window, isolation=isolation,
            whiten_order=order, air_data=air))
        sigma, thresholds, whitening = front_calibration(
            op, cfg, [[flights[j[0]] for j in level] for level in calibration], args.margin)
        cfg = dataclasses.replace(cfg, front=dataclasses.replace(cfg.front, sigma=sigma, thresholds=thresholds,
                                                                whitening=whitening))
        false_alarms = sum(judge(op, cfg, flights[j[0]])[0] is not None for j in test)
        cells = []
        for c in CASES:
            cell = []
            for sigma_ftps in (1.0, 3.0):
                label, sc, _ = cases[(c, sigma_ftps)]
                onset = int(round(sc.damage[0].at_s / period))
                early, alarm, named = judge(op, cfg, flights[label], onset)
                if early is not None:
                    cell.append("false alarm before")
                elif alarm is None:
                    cell.append("none")
                else:
                    cell.append(f"{(alarm - onset + 1) * period:.2f} s → {named}" + ("" if named == c else " ✗"))
            cells.append(" / ".join(cell))
        numbers = " | ".join(", ".join(f"{v:.3g}" for v in values) for values in (sigma, thresholds))
        lines.append(f"| {'yes' if air else 'no'} | {order} | {drift:g} | {isolation} | {window:g} | {numbers} "
                     f"| {false_alarms} of {len(test)} flights | "
                     + " | ".join(cells) + " |")
    return lines + [""]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--campaign",
                        default=str(Path(__file__).resolve().parent.parent / "campaigns/detector_gtm.toml"))
    parser.add_argument("--speeds", default="90 kt,100 kt")
    parser.add_argument("--calibration-seeds", type=seed_list, default="1,4,5,6", help="each flown at σ = 1 and 3 ft/s")
    parser.add_argument("--test-seeds", type=seed_list, default="2,3")
    parser.add_argument("--test-seed-3", type=int, default=7)
    parser.add_argument("--duration", type=float, default=300.0, help="of each calibration flight [s]")
    parser.add_argument("--test-duration", type=float, default=600.0, help="of each nominal test flight [s]")
    parser.add_argument("--after-onset", type=float, default=20.0, help="flown after each damage onset [s]")
    parser.add_argument("--whiten-orders", type=lambda s: [int(v) for v in s.split(",")], default="0,2",
                        help="the front's whiten_order values tried (0: not whitened)")
    parser.add_argument("--air-data", type=lambda s: [bool(int(v)) for v in s.split(",")], default="1",
                        help="the front's air_data values tried (1: the measured wind predicted, 0: not)")
    parser.add_argument("--drifts", type=lambda s: [float(v) for v in s.split(",")], default="1")
    parser.add_argument("--margin", type=float, default=2.0)
    parser.add_argument("--sigma-tau", type=float, default=30.0, help="time constant of the running σ [s]")
    parser.add_argument("--isolation-windows", type=lambda s: [float(v) for v in s.split(",")], default="1",
                        help="the front's isolation_s values tried [s]")
    parser.add_argument("--isolations", type=lambda s: s.split(","), default="scaled",
                        help="the front's isolation rules tried")
    parser.add_argument("--noise-only", action="store_true", help="only the noise table (two flights per speed)")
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
             "from the onset to the alarm → the case declared (✗: not the flown one).", ""]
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
