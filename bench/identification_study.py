"""How close the chapter-11 damaged model's identification (Â2, B̂2, f̂0) comes to the truth, over
time after the damage (issue 28 item 6): the 25 % left wing-tip loss (case 4) at 90 kt on the 2009
mass properties, as campaigns/detector_gtm.toml flies it (shipped FCC, σ = 1 ft/s turbulence,
sensor noise, onset 60 s), through the codec, as the detector node sees it.

- Truth: GTM_DesignSim's linmodel procedure on our plant (`ftc linearize --damage 4
  --linmodel-settle`: the Jacobians after 0.1 s of damaged flight, which reproduce the
  dissertation's printed (A2, B2) of (4.4.1) within 3 %), continuous time, inputs elevator and
  rudder [per deg]. Before the onset the healthy linearization (A1, B1) is the truth.
- Identified: the fully coupled estimator of §11.3.2 (11.3.32) (DamageDetector.identified_damaged_model,
  the discrete (Â, B̂, f̂0) at T over Δx, Δu), taken to continuous time exactly:
  logm([[Â, B̂, f̂0], [0, I, 0], [0, 0, 1]]) / T (the zero-order-hold relation inverted).
- Score: over the entries of A and of the elevator and rudder columns of B whose truth is ≥ 0.05 in
  magnitude (as the linmodel check), the relative error |est − truth| / |truth|: median, 90th
  percentile and how many are within 3 %, 10 % and 30 %.
- Baseline: batch least squares of Δx(k+1) = A Δx(k) + B Δu(k) + f on the same samples, from the
  onset to t (unfiltered), scored the same way: how much the closed-loop flight itself can tell.
- f̂0: the detector regresses high-passed signals (core.HighPass, τ = highpass_s), which take a
  constant offset out, so f̂0 follows the damage's step through that filter and decays; it is shown
  on the rows ẇ, q̇, ṗ against the derivative at the held trim f(x0, u0) (`ftc linearize --damage 4`),
  the size of the step.

    .venv/bin/python bench/identification_study.py [--seeds 1,8] [--out docs/results/studies/identification.md]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy.linalg import logm

from detector_service.system import DetectorSystem
from ftc_stack import provenance
from ftc_stack.calibration import flight as fly_offline
from ftc_stack.campaign import spec
from ftc_stack.tradeoff import seed_list
from plant_service.trim import model_for, operating_point

ROOT = Path(__file__).resolve().parent.parent
ENTRY = "90 kt: 25 % left wing off (case 4)"
AFTER_ONSET_S = (-1.0, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 60.0, 115.0)   # the flight ends at 120 s
COMPARED_INPUTS = ("elevator_deg", "rudder_deg")
F_ROWS = ("w_b_ftps", "q_radps", "p_radps")


def continuous(A: np.ndarray, B: np.ndarray, f: np.ndarray, period_s: float):
    """(A_c, B_c, f_c) whose zero-order-hold sampling at period_s is (A, B, f) (f: a held unit input)."""
    n, m = B.shape
    sampled = np.eye(n + m + 1)
    sampled[:n, :n], sampled[:n, n:n + m], sampled[:n, -1] = A, B, f
    generator = logm(sampled) / period_s
    generator = np.real_if_close(generator, tol=1e6).real
    return generator[:n, :n], generator[:n, n:n + m], generator[:n, -1]


def score(est: np.ndarray, truth: np.ndarray) -> dict:
    big = np.abs(truth) >= 0.05
    rel = np.abs(est[big] - truth[big]) / np.abs(truth[big])
    return {"n": int(big.sum()), "median": float(np.median(rel)), "p90": float(np.quantile(rel, 0.9)),
            **{f"within {int(100 * t)} %": int((rel <= t).sum()) for t in (0.03, 0.1, 0.3)}}


def identified_over_time(seed: int) -> dict:
    """The identified continuous model at each AFTER_ONSET_S of the campaign's flight on `seed`."""
    campaign = spec.load(ROOT / "campaigns/detector_gtm.toml")
    sc = next(cs.scenario for cs in campaign.scenarios if cs.entry == ENTRY)
    sc = dataclasses.replace(sc, seed=seed)
    onset_s = sc.damage[0].at_s
    op = operating_point(model_for(sc.plant_config()))
    system = DetectorSystem(op, sc.detector)
    columns = [sc.detector.inputs.index(n) for n in COMPARED_INPUTS]
    flown = fly_offline(sc)
    wanted = {int(round((onset_s + t) / sc.period_s)): t for t in AFTER_ONSET_S}
    onset = int(round(onset_s / sc.period_s))
    dx, du = flown.perturbations(system)
    out, batch = {}, {}
    for k, (x, u) in enumerate(zip(flown.x, flown.u)):
        system.step(k * sc.period_s, x, u)
        if k in wanted:
            A, B, f = system.damage.identified_damaged_model()
            Ac, Bc, fc = continuous(A, B, f, sc.period_s)
            out[wanted[k]] = (Ac, Bc[:, columns], fc)
            if k > onset + 1:
                regressors = np.hstack([dx[onset:k - 1], du[onset:k - 1], np.ones((k - 1 - onset, 1))])
                theta = np.linalg.lstsq(regressors, dx[onset + 1:k], rcond=None)[0].T
                n = dx.shape[1]
                Al, Bl, fl = continuous(theta[:, :n], theta[:, n:-1], theta[:, -1], sc.period_s)
                batch[wanted[k]] = (Al, Bl[:, columns], fl)
    return {"seed": seed, "models": out, "batch": batch, "state_names": op.state_names}


def truths() -> dict:
    campaign = spec.load(ROOT / "campaigns/detector_gtm.toml")
    sc = next(cs.scenario for cs in campaign.scenarios if cs.entry == ENTRY)
    model = model_for(sc.plant_config())
    damaged = model.linearize(4, False, settle_s=0.1)
    healthy = model.linearize(0, False, settle_s=0.0)
    held = model.linearize(4, False, settle_s=0.0)
    assert tuple(damaged["input_names"]) == COMPARED_INPUTS
    return {"damaged": (np.array(damaged["A"]), np.array(damaged["B"])),
            "healthy": (np.array(healthy["A"]), np.array(healthy["B"])),
            "f_held": np.array(held["f0"]) - np.array(healthy["f0"])}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=seed_list, default="1,8")
    parser.add_argument("--out", default="")
    args = parser.parse_args()
    truth = truths()
    with ProcessPoolExecutor(min(2, len(args.seeds))) as pool:
        runs = list(pool.map(identified_over_time, args.seeds))
    made = provenance.made_by(" ".join(["bench/identification_study.py", *sys.argv[1:]]))
    names = runs[0]["state_names"]
    rows_f = [names.index(n) for n in F_ROWS]
    lines = ["# The identified damaged model against the truth", "",
             f"Made by `{made['command']}` at {made['commit']} on {made['date']} (the method: the script's "
             f"docstring). Flight: campaigns/detector_gtm.toml's \"{ENTRY}\", onset 60 s, per seed. Truth "
             "after the onset: the linmodel (A2, B2); before it: the healthy (A1, B1). Relative error over "
             "the entries ≥ 0.05 in magnitude.", "",
             "| seed | t − onset [s] | identified by | A: entries, median, p90, ≤ 3 % / 10 % / 30 % "
             "| B (elevator, rudder): entries, median, p90, ≤ 3 % / 10 % / 30 % | f̂0 − f̂0(before) on "
             + ", ".join(F_ROWS) + " (step at the held trim: "
             + ", ".join(f"{truth['f_held'][i]:.3g}" for i in rows_f) + ") |",
             "|---|---|---|---|---|---|"]
    for run in runs:
        before = run["models"][AFTER_ONSET_S[0]][2]
        for t in sorted(run["models"]):
            A_true, B_true = truth["healthy" if t < 0 else "damaged"]
            for label, models in (("detector (11.3.32)", run["models"]), ("batch least squares", run["batch"])):
                if t not in models:
                    continue
                Ac, Bc, fc = models[t]
                cells = []
                for est, tru in ((Ac, A_true), (Bc, B_true)):
                    s = score(est, tru)
                    cells.append(f"{s['n']}, {100 * s['median']:.0f} %, {100 * s['p90']:.0f} %, "
                                 f"{s['within 3 %']} / {s['within 10 %']} / {s['within 30 %']}")
                shift = ", ".join(f"{fc[i] - before[i]:.3g}" for i in rows_f) if models is run["models"] else "—"
                lines.append(f"| {run['seed']} | {t:g} | {label} | {cells[0]} | {cells[1]} | {shift} |")
    # the entries the damage changes most: the identified against both truths at the last time
    last = max(AFTER_ONSET_S)
    (A1, _B1), (A2, _B2) = truth["healthy"], truth["damaged"]
    changed = np.argsort(-np.abs(A2 - A1), axis=None)[:8]
    lines += ["", f"The eight entries of A the damage changes most, at t − onset = {last:g} s:", "",
              "| entry | healthy A1 | damaged A2 (linmodel) | " + " | ".join(
                  f"detector, seed {r['seed']} | least squares, seed {r['seed']}" for r in runs) + " |",
              "|---|---|---|" + "---|---|" * len(runs)]
    for flat in changed:
        i, j = np.unravel_index(flat, A1.shape)
        lines.append(f"| ∂{names[i]}˙/∂{names[j]} | {A1[i, j]:.4g} | {A2[i, j]:.4g} | "
                     + " | ".join(f"{r['models'][last][0][i, j]:.4g} | {r['batch'][last][0][i, j]:.4g}"
                                  for r in runs) + " |")
    text = "\n".join(lines)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
