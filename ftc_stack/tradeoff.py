"""Detection delay against false-alarm rate of the damage front (`ftc tradeoff`, issue 28 item 5).

For one calibration (the scenario's [detector.front]: σ_j, h_c and ν, as `ftc calibrate` measured
them) and many seeds, the threshold margin m scales every h_c; m = 1 is the calibration as shipped.

- Nominal flights (`--flights SIGMA:SEEDS`: each seed at turbulence σ [ft/s]): the front runs with
  its thresholds off and keeps its log-likelihood ratios ℓ_c(k); Page's CUSUM is then replayed on
  them for every m, restarted at each alarm (hypothesis_bank.DamageFront.step's recurrence), so a
  flight can raise several. False alarms per hour = alarms / flight hours, per turbulence level.
- Damage flights (`--damage-flights SIGMA:SEEDS`: every damage case of the operating point, onset
  at `--onset` s): the front itself runs at each m, giving the delay from the onset to its alarm
  and the case it declares (an alarm before the onset counts as a false alarm of that flight).

Every flight is flown offline through the codec, as the detector node sees it
(ftc_stack.calibration.flight), by a pool of local processes or on a Dask cluster (`--dask`, the
campaign machinery: ftc_stack.campaign.cluster); only the reduced results travel back. Writes a
markdown table and one PNG per scenario.
"""

from __future__ import annotations

import dataclasses
import os
import re
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from detector_service import hypothesis_bank as hb
from ftc_bus.errors import ConfigError
from ftc_stack import provenance
from ftc_stack.calibration import flight as fly_offline, nominal, with_turbulence
from ftc_stack.scenario import Scenario
from plant_service.config import DamageEvent
from plant_service.trim import model_for, operating_point


@dataclasses.dataclass(frozen=True)
class Job:
    label: str
    scenario: Scenario
    sigma_ftps: float
    seed: int
    case: int = 0                 # 0: a nominal flight
    margins: tuple[float, ...] = ()


def seed_list(text: str) -> list[int]:
    """"2,3,7-20" → [2, 3, 7, 8, …, 20]; ConfigError otherwise."""
    seeds = []
    try:
        for part in (p.strip() for p in text.split(",") if p.strip()):
            first, _, last = part.partition("-")
            seeds += list(range(int(first), int(last or first) + 1))
    except ValueError:
        raise ConfigError(f"expected seeds such as 2,3,7-20, got {text!r}") from None
    return seeds


def levels(specs: list[str], option: str) -> list[tuple[float, list[int]]]:
    """["1:8-17", "3:18,19"] → [(1.0, [8 … 17]), (3.0, [18, 19])]; ConfigError otherwise."""
    out = []
    for spec in specs:
        sigma, sep, seeds = spec.partition(":")
        try:
            sigma_ftps = float(sigma)
        except ValueError:
            sigma_ftps = -1.0
        if not sep or not sigma_ftps >= 0 or not seed_list(seeds):
            raise ConfigError(f"{option}: expected SIGMA_FTPS:SEEDS such as 1:8-17, got {spec!r}")
        out.append((sigma_ftps, seed_list(seeds)))
    return out


def jobs_for(template: Scenario, flights, damage_flights, duration_s: float, onset_s: float, after_onset_s: float,
             margins: tuple[float, ...]) -> list[Job]:
    """The nominal and damage flights of one scenario (its damage and faults removed, wind kept)."""
    if not any(f.kind == "wind" for f in template.faults):
        raise ConfigError("the scenario needs a [[faults]] kind = \"wind\" entry to set the turbulence σ on")
    op = operating_point(model_for(nominal(template).plant_config()))
    if not op.damage_models or template.detector.front.thresholds == ():
        raise ConfigError("the scenario's detector has no damage front (no damage models or no "
                          "[detector.front] calibration)")
    base = nominal(template)
    jobs = []
    for sigma, seeds in flights:
        for seed in seeds:
            sc = with_turbulence(dataclasses.replace(base, seed=seed, duration_s=duration_s), sigma)
            jobs.append(Job(f"nominal σ={sigma:g} seed {seed}", sc, sigma, seed))
    for sigma, seeds in damage_flights:
        for seed in seeds:
            for model in op.damage_models:
                sc = with_turbulence(dataclasses.replace(
                    base, seed=seed, duration_s=onset_s + after_onset_s,
                    damage=(DamageEvent(model.case, onset_s),)), sigma)
                jobs.append(Job(f"case {model.case} σ={sigma:g} seed {seed}", sc, sigma, seed, model.case, margins))
    return jobs


def cusum_alarms(llr: np.ndarray, thresholds: np.ndarray, drift: float) -> list[list[tuple[int, int]]]:
    """Page's CUSUM S_c(k) = max(0, S_c(k−1) + ℓ_c(k) − ν) on the tested samples' ℓ (samples, cases)
    against each row of thresholds (margins, cases), restarted at every alarm: per row its alarms,
    (sample index into llr, the damage case index c whose S_c / h_c was largest)."""
    statistic = np.zeros_like(thresholds)
    alarms: list[list[tuple[int, int]]] = [[] for _ in thresholds]
    for k, step in enumerate(llr - drift):
        statistic = np.maximum(statistic + step, 0.0)
        hit = np.any(statistic > thresholds, axis=1)
        if hit.any():
            for row in np.flatnonzero(hit):
                alarms[row].append((k, int(np.argmax(statistic[row] / thresholds[row]))))
            statistic[hit] = 0.0
    return alarms


def evaluate(job: Job) -> dict:
    """Fly one job and reduce it (on a worker): a nominal flight's ℓ_c at its tested samples; a
    damage flight's (alarm sample, declared case) per margin."""
    sc = job.scenario
    cfg = sc.detector
    op = operating_point(model_for(nominal(sc).plant_config()))
    models = hb.hypotheses(op, tuple(cfg.inputs), air_data=cfg.front.air_data)
    flown = fly_offline(sc)
    steps = list(flown.front_steps(op, cfg.inputs))
    if job.case == 0:
        unbounded = (float("inf"),) * (len(models) - 1)
        front = hb.DamageFront(models, dataclasses.replace(cfg.front, thresholds=unbounded), cfg.period_s,
                               op.state_names)
        llr = []
        for step in steps:
            front.step(*step)
            if front.tested:
                llr.append(front.llr.copy())
        return {"label": job.label, "hours": len(steps) * cfg.period_s / 3600, "llr": np.array(llr),
                "cases": [m.case for m in models[1:]]}
    outcomes = []
    for m in job.margins:
        settings = dataclasses.replace(cfg.front, thresholds=tuple(m * h for h in cfg.front.thresholds))
        front = hb.DamageFront(models, settings, cfg.period_s, op.state_names)
        alarm = declared = None
        for k, step in enumerate(steps):
            d = front.step(*step)
            if d.alarm_raised:
                alarm = k
            if d.changed and d.declared is not None:
                declared = d.declared.case
                break
        outcomes.append((alarm, declared))
    return {"label": job.label, "onset": int(round(sc.damage[0].at_s / cfg.period_s)), "outcomes": outcomes}


def run_jobs(jobs: list[Job], dask: str = "", processes: int | None = None) -> list[dict]:
    """evaluate() over the jobs: on the Dask cluster at `dask` ("local:N", "tcp://HOST:8786") or a
    local process pool; results in job order."""
    if dask:
        from ftc_stack.campaign import cluster
        return cluster.map_tasks(dask, evaluate, jobs)
    with ProcessPoolExecutor(processes or os.cpu_count() or 1) as pool:
        return list(pool.map(evaluate, jobs))


@dataclasses.dataclass
class Point:
    """One margin at one turbulence level."""
    margin: float
    sigma_ftps: float
    hours: float
    false_alarms: int
    false_alarm_cases: dict[int, int]           # how many of them each damage case raised
    delays_s: dict[int, list[float | None]]     # per case, per seed: onset → alarm (None: no alarm after it)
    named: dict[int, list[bool]]                # per case, per seed: declared its own case
    early: int                                  # damage flights alarmed before the onset


def points(jobs: list[Job], results: list[dict], margins: tuple[float, ...], front: hb.FrontSettings,
           period_s: float) -> list[Point]:
    """The trade-off per (turbulence level, margin) from evaluate()'s results."""
    out = []
    for sigma in sorted({j.sigma_ftps for j in jobs}):
        mine = [(j, r) for j, r in zip(jobs, results) if j.sigma_ftps == sigma]
        nominal_runs = [r for j, r in mine if j.case == 0]
        thresholds = np.outer(margins, front.thresholds)
        by_case: list[dict[int, int]] = [{} for _ in margins]
        for r in nominal_runs:
            if len(r["llr"]):
                for i, alarms in enumerate(cusum_alarms(r["llr"], thresholds, front.drift)):
                    for _k, c in alarms:
                        case = r["cases"][c]
                        by_case[i][case] = by_case[i].get(case, 0) + 1
        for i, m in enumerate(margins):
            delays: dict[int, list] = {}
            named: dict[int, list] = {}
            early = 0
            for j, r in mine:
                if j.case == 0:
                    continue
                alarm, declared = r["outcomes"][i]
                if alarm is not None and alarm < r["onset"]:
                    early += 1
                    alarm = None
                delays.setdefault(j.case, []).append(None if alarm is None else (alarm - r["onset"] + 1) * period_s)
                named.setdefault(j.case, []).append(alarm is not None and declared == j.case)
            out.append(Point(m, sigma, sum(r["hours"] for r in nominal_runs), sum(by_case[i].values()),
                             dict(sorted(by_case[i].items())), delays, named, early))
    return out


def table(pts: list[Point]) -> list[str]:
    cases = sorted({c for p in pts for c in p.delays_s})
    lines = ["| σ [ft/s] | margin m | false alarms / flight hours (by case) | per hour "
             "| damage flights alarmed early | "
             + " | ".join(f"case {c}: worst delay [s], named" for c in cases) + " |",
             "|---|---|---|---|---|" + "---|" * len(cases)]
    for p in pts:
        cells = []
        for c in cases:
            delays = p.delays_s.get(c, [])
            if not delays:
                cells.append("—")
                continue
            detected = [d for d in delays if d is not None]
            missed = len(delays) - len(detected)
            worst = f"{max(detected):.2f}" + (f" ({missed} missed)" if missed else "") if detected else "none"
            cells.append(f"{worst}, {sum(p.named.get(c, []))}/{len(delays)}")
        rate = p.false_alarms / p.hours if p.hours else float("nan")
        by_case = ", ".join(f"case {c}: {n}" for c, n in p.false_alarm_cases.items())
        lines.append(f"| {p.sigma_ftps:g} | {p.margin:g} | {p.false_alarms} / {p.hours:.2f} h"
                     f"{f' ({by_case})' if by_case else ''} | {rate:.3g} | "
                     f"{p.early} | " + " | ".join(cells) + " |")
    return lines


def plot(pts: list[Point], title: str, path: Path) -> None:
    """Per turbulence level: the median delay of each case (over the seeds that alarmed after the
    onset; an open marker where some seed did not) against false alarms per hour, one point per
    margin."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sigmas = sorted({p.sigma_ftps for p in pts})
    fig, axes = plt.subplots(1, len(sigmas), figsize=(6.5 * len(sigmas), 4.8), squeeze=False)
    for ax, sigma in zip(axes[0], sigmas):
        mine = [p for p in pts if p.sigma_ftps == sigma]
        hours = max(p.hours for p in mine) or 1.0
        for case in sorted({c for p in mine for c in p.delays_s}):
            xs, ys, ms, whole = [], [], [], []
            for p in mine:
                delays = [d for d in p.delays_s.get(case, []) if d is not None]
                if delays:
                    xs.append(p.false_alarms / hours)
                    ys.append(float(np.median(delays)))
                    ms.append(p.margin)
                    whole.append(len(delays) == len(p.delays_s[case]))
            line, = ax.plot(xs, ys, label=f"case {case}")
            colour = line.get_color()
            for x, y, m, full in zip(xs, ys, ms, whole):
                ax.plot([x], [y], marker="o", color=colour, markerfacecolor=colour if full else "none")
                ax.annotate(f"{m:g}", (x, y), textcoords="offset points", xytext=(3, 3), fontsize=7, color=colour)
        ax.set_xscale("symlog", linthresh=1.0 / hours)
        ax.set_xlim(left=-0.2 / hours)
        ax.set_yscale("log")
        ax.set_xlabel(f"false alarms per hour ({hours:.1f} h of nominal flight)")
        ax.set_ylabel("median delay onset → alarm [s]")
        ax.set_title(f"σ = {sigma:g} ft/s (labels: margin m on h_c; open: a seed missed)", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(entries: list[tuple[str, Scenario]], args, command: str) -> str:
    """Fly every entry's jobs together (one pool or cluster), write the PNGs into args.out and
    return the markdown report."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    margins = tuple(args.margins)
    flights = levels(args.flights, "--flights")
    damage = levels(args.damage_flights, "--damage-flights")
    planned = [(name, sc, jobs_for(sc, flights, damage, args.duration, args.onset, args.after_onset, margins))
               for name, sc in entries]
    results = run_jobs([j for _n, _s, jobs in planned for j in jobs], args.dask, args.processes)
    made = provenance.made_by(command)
    lines = ["# Damage front: detection delay against false alarms", "",
             f"Made by `{made['command']}` at {made['commit']} on {made['date']} (the method: "
             "ftc_stack/tradeoff.py's docstring). A threshold margin m scales every calibrated h_c (m = 1: "
             "as shipped). A case cell: the worst delay onset → alarm over the damage seeds, and how many "
             "of them declared the flown case.", ""]
    start = 0
    for name, sc, jobs in planned:
        mine, start = results[start:start + len(jobs)], start + len(jobs)
        pts = points(jobs, mine, margins, sc.detector.front, sc.period_s)
        tag = re.sub(r"[^a-z0-9]+", "-", name.lower()).strip("-")
        plot(pts, name, out / f"tradeoff-{tag}.png")
        front = sc.detector.front
        lines += [f"## {name}", "",
                  f"Front: ν = {front.drift:g}, σ_j = {list(front.sigma)}, h_c = {list(front.thresholds)}; "
                  f"nominal flights of {args.duration:g} s: {', '.join(args.flights)}; damage flights "
                  f"(onset {args.onset:g} s, flown {args.after_onset:g} s after): "
                  f"{', '.join(args.damage_flights)}. Plot: [tradeoff-{tag}.png](tradeoff-{tag}.png).", "",
                  *table(pts), ""]
    return "\n".join(lines)
