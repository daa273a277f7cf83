"""Plant step cost: the nonlinear GTM T2 against JSBSim's 737 at the same integration rate, in one run.

    .venv/bin/pip install jsbsim        # benchmark-only extra (PyPI)
    .venv/bin/python bench/bench_plant.py

Both fly 20 simulated seconds from a trimmed cruise at a 100 Hz integration rate (our RK4 with
10 ms steps, two per 20 ms sample, ideal actuators and the engine lag; JSBSim's default
integrators with dt = 10 ms). Reports wall time
per simulated second for both and the ratio (goal: ours within 2x of JSBSim's), plus where our time
goes (per derivative evaluation: table look-ups, coefficient assembly, the rest).
"""

from __future__ import annotations

import cProfile
import json
import pstats
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from plant_service.faults import NO_FAULTS  # noqa: E402
from plant_service.gtm_plant import NonlinearGTM  # noqa: E402

SIM_S = 20.0
DT = 0.01


def gtm_wall_per_sim_s(sim_s: float) -> tuple[float, dict]:
    plant = NonlinearGTM(0.02, parameter_set="v1308", eas_kts=90.0, integration_step_s=DT, ideal_actuators=True)
    x, u = plant.initial_state(), plant.u_trim
    samples = int(sim_s / plant.period_s)
    t0 = time.perf_counter()
    for _ in range(samples):
        x = plant.step(x, u, NO_FAULTS)
    wall = time.perf_counter() - t0
    profile = cProfile.Profile()
    profile.enable()
    for _ in range(50):
        x = plant.step(x, u, NO_FAULTS)
    profile.disable()
    stats = pstats.Stats(profile)
    total = stats.total_tt
    share = {}
    for (filename, _line, func), (_cc, _nc, tottime, _cum, _callers) in stats.stats.items():
        key = f"{Path(filename).name}:{func}"
        share[key] = share.get(key, 0.0) + tottime
    top = dict(sorted(((k, round(100 * v / total, 1)) for k, v in share.items()), key=lambda kv: -kv[1])[:6])
    return wall / sim_s, top


def jsbsim_wall_per_sim_s(sim_s: float) -> float | None:
    try:
        import jsbsim
    except ImportError:
        return None
    fdm = jsbsim.FGFDMExec(None)
    fdm.set_debug_level(0)
    fdm.load_model("737")
    fdm.load_ic("cruise_init", True)
    fdm.set_dt(DT)
    fdm.run_ic()
    steps = int(sim_s / DT)
    t0 = time.perf_counter()
    for _ in range(steps):
        fdm.run()
    return (time.perf_counter() - t0) / sim_s


def main() -> int:
    sim_s = 2.0 if "--quick" in sys.argv else SIM_S
    ours, where = gtm_wall_per_sim_s(sim_s)
    theirs = jsbsim_wall_per_sim_s(sim_s)
    result = {"integration_rate_hz": 1 / DT, "gtm_wall_s_per_sim_s": ours, "gtm_sim_s_per_wall_s": 1 / ours,
              "jsbsim_737_wall_s_per_sim_s": theirs,
              "ratio_gtm_over_jsbsim": None if theirs is None else ours / theirs,
              "gtm_time_share_pct": where}
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
