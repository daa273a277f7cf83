"""Plant speed against JSBSim's 737, side by side in one process, and the offline loop's speed.

    .venv/bin/pip install jsbsim        # benchmark-only extra (PyPI)
    .venv/bin/python bench/bench_plant.py [--quick] [--repetitions N] [--sim-s S]

Contenders, flown from trim for S simulated seconds each, interleaved (one of each per round, N
rounds), so that machine load falls on all alike:
- JSBSim's 737 at 100 Hz (dt = 10 ms), its two polled `<input>` sockets taken out of a copy of
  737.xml (the shipped file binds and polls them every frame);
- the compiled GTM (v1308) at 100 Hz, ideal actuators: one RK4 step of 10 ms per sample;
- the compiled GTM with the realistic actuators of the `flight` configuration (2009 set, T = 30 ms,
  5 ms steps: servos, rate and position limits, the three loop delays, the engine lag);
- the NumPy oracle (plant_service.gtm.reference) on the 100 Hz ideal case: what the plant cost
  before it was compiled (one round, a tenth of S: it is slow).
Reported: simulated seconds per wall second, median over rounds, and per round the GTM / JSBSim
ratio of those. Then the offline loop (ftc_stack.offline: plant + FCC + the whole detector bank
through the MAVLink codec) on ftc_stack/scenarios/flight_gtm.toml, with a profile of where its
time goes, grouped by package.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import os
import pstats
import re
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ftc_stack import offline  # noqa: E402
from ftc_stack import scenario as scenario_mod  # noqa: E402
from plant_service.faults import NO_FAULTS  # noqa: E402
from plant_service.gtm import reference  # noqa: E402
from plant_service.gtm_plant import GtmState, NonlinearGTM  # noqa: E402

from timing import report  # noqa: E402  (bench/timing.py; the scripts run from bench/)

JSBSIM_DT_S = 0.01


def jsbsim_root_without_sockets() -> str | None:
    """A copy of JSBSim's data with the 737's `<input>` sockets removed, or None without jsbsim."""
    try:
        import jsbsim
    except ImportError:
        return None
    source = jsbsim.get_default_root_dir()
    root = tempfile.mkdtemp(prefix="jsbsim-")
    for part in ("aircraft/737", "engine", "systems"):
        if os.path.isdir(os.path.join(source, part)):
            shutil.copytree(os.path.join(source, part), os.path.join(root, part))
    model = Path(root, "aircraft/737/737.xml")
    text, removed = re.subn(r"<input port=[^>]*/>|<input port=[^>]*>.*?</input>", "", model.read_text(), flags=re.S)
    if removed != 2:
        raise RuntimeError(f"expected the 737's two <input> sockets, removed {removed}")
    model.write_text(text)
    return root


def jsbsim_sim_s_per_wall_s(root: str, sim_s: float) -> float:
    import jsbsim
    fdm = jsbsim.FGFDMExec(root)
    fdm.set_debug_level(0)
    fdm.load_model("737")
    fdm.load_ic("cruise_init", True)
    fdm.set_dt(JSBSIM_DT_S)
    fdm.run_ic()
    steps = int(round(sim_s / JSBSIM_DT_S))
    t0 = time.perf_counter()
    for _ in range(steps):
        fdm.run()
    return sim_s / (time.perf_counter() - t0)


def gtm_sim_s_per_wall_s(plant: NonlinearGTM, sim_s: float) -> float:
    x, u = plant.initial_state(), plant.u_trim
    samples = int(round(sim_s / plant.period_s))
    t0 = time.perf_counter()
    for _ in range(samples):
        x = plant.step(x, u, NO_FAULTS)
    wall = time.perf_counter() - t0
    assert plant.validity(x) is None
    return samples * plant.period_s / wall


class OracleGTM(NonlinearGTM):
    def step(self, x, u, faults):
        return GtmState(reference.step(self, x.vector, u, faults, self._rng), self.layout)


def _where(filename: str) -> str:
    """A profile entry's place: the project's module (package/file), a third-party package's name,
    or the interpreter (built-ins and the standard library)."""
    path = Path(filename)
    if "site-packages" in path.parts:
        return path.parts[path.parts.index("site-packages") + 1]
    if path.is_relative_to(ROOT):
        return str(path.relative_to(ROOT))
    return "python (built-ins, stdlib)"


def offline_loop(sim_s: float) -> dict:
    """The offline loop on the flight configuration, and its profile by package."""
    sc = scenario_mod.load(Path(scenario_mod.DEFAULT_SCENARIO).with_name("flight_gtm.toml"))
    sc = dataclasses.replace(sc, duration_s=sim_s)
    offline.run(dataclasses.replace(sc, duration_s=min(sim_s, 1.0)))        # warm: caches, first calls
    t0 = time.perf_counter()
    offline.run(sc)
    wall = time.perf_counter() - t0
    profile = cProfile.Profile()
    profile.enable()
    offline.run(sc)
    profile.disable()
    stats = pstats.Stats(profile)
    shares: dict[str, float] = {}
    for (filename, _line, _func), (_cc, _nc, tottime, _cum, _callers) in stats.stats.items():
        shares[_where(filename)] = shares.get(_where(filename), 0.0) + tottime
    total = stats.total_tt
    top = dict(sorted(((k, round(100 * v / total, 1)) for k, v in shares.items()), key=lambda kv: -kv[1])[:12])
    return {"scenario": "flight_gtm.toml", "sim_s": sim_s, "realtime_factor": sim_s / wall,
            "profile_share_pct": top}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="tiny sizes: checks that the benchmark runs")
    parser.add_argument("--repetitions", type=int, default=None, help="interleaved rounds (default 5; quick 1)")
    parser.add_argument("--sim-s", type=float, default=None, help="simulated seconds per run (default 20; quick 0.3)")
    parser.add_argument("--out", type=Path, help="also write the result here, with the command and commit that made it")
    args = parser.parse_args()
    rounds = args.repetitions or (1 if args.quick else 5)
    sim_s = args.sim_s or (0.3 if args.quick else 20.0)
    root = jsbsim_root_without_sockets()
    ideal = NonlinearGTM(0.01, parameter_set="v1308", eas_kts=90.0, ideal_actuators=True)
    realistic = NonlinearGTM(0.03, parameter_set="2009", eas_kts=90.0, gamma_deg=1.0)
    oracle = OracleGTM(0.01, parameter_set="v1308", eas_kts=90.0, ideal_actuators=True)
    for plant in (ideal, realistic):
        gtm_sim_s_per_wall_s(plant, 0.1)                  # first call: the kernel from numba's cache
    runs: dict[str, list[float]] = {"jsbsim_737_100Hz": [], "gtm_ideal_100Hz": [], "gtm_realistic_flight": []}
    for _ in range(rounds):
        if root:
            runs["jsbsim_737_100Hz"].append(jsbsim_sim_s_per_wall_s(root, sim_s))
        runs["gtm_ideal_100Hz"].append(gtm_sim_s_per_wall_s(ideal, sim_s))
        runs["gtm_realistic_flight"].append(gtm_sim_s_per_wall_s(realistic, sim_s))
        print(f"round: { {k: round(v[-1], 1) for k, v in runs.items() if v} }", file=sys.stderr, flush=True)
    result = {"rounds": rounds, "sim_s_per_run": sim_s,
              "sim_s_per_wall_s_median": {k: statistics.median(v) for k, v in runs.items() if v},
              "numpy_oracle_ideal_100Hz_sim_s_per_wall_s": gtm_sim_s_per_wall_s(oracle, max(sim_s / 10, 0.1))}
    if root:
        jsb = runs["jsbsim_737_100Hz"]
        for name in ("gtm_ideal_100Hz", "gtm_realistic_flight"):
            ratios = [g / j for g, j in zip(runs[name], jsb)]
            result[f"{name}_over_jsbsim"] = {"median": statistics.median(ratios), "min": min(ratios),
                                             "max": max(ratios)}
        shutil.rmtree(root, ignore_errors=True)
    result["offline_loop"] = offline_loop(3.0 if args.quick else 60.0)
    report(result, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
