"""Soak: a fleet of N vehicles (default 20), each a whole stack (plant, FCC, detector as their own
processes; one ground station for all; one Zenoh router), in real time at 50 Hz for ten minutes.

Reported per vehicle and over the fleet: samples flown, samples the ground station missed (its own
count), FCC answers that missed their 20 ms deadline (the plant held the previous command), and
the plant's answer latency (state published -> the FCC's command received) median and p99; plus
the CPU the fleet's processes used (user + system, all services and the ground station) per
vehicle-sample, which says how many whole stacks the machine's cores can fly in real time.
"No sample lost" means missed = 0 for every vehicle.

    .venv/bin/python bench/soak.py [--vehicles 20] [--duration 600] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from ftc_stack.launcher import Fleet  # noqa: E402
from ftc_stack.scenario import variant_text  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", type=int, default=20)
    parser.add_argument("--duration", type=float, default=600.0, help="seconds of flight (real time)")
    parser.add_argument("--out", default=None, help="keep the run folder here (default: a temporary one)")
    parser.add_argument("--quick", action="store_true", help="2 vehicles for 6 s (smoke test)")
    args = parser.parse_args()
    vehicles, duration = (2, 6.0) if args.quick else (args.vehicles, args.duration)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out) if args.out else Path(tmp) / "soak"
        out.mkdir(parents=True, exist_ok=True)
        paths = []
        for vid in range(1, vehicles + 1):
            path = out / f"vehicle{vid}.toml"
            text = variant_text(vehicle_id=vid, clock="realtime", duration_s=duration, name=f"soak vehicle {vid}")
            path.write_text(text.replace("at_s = 30.0", f"at_s = {min(30.0, duration / 2)}"))   # the demo's damage
            paths.append(str(path))
        fleet = Fleet(paths, out)
        cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.monotonic()
        load0 = os.getloadavg()
        try:
            fleet.start()
            codes = fleet.wait(timeout_s=duration + 300)
        finally:
            fleet.stop()
        wall = time.monotonic() - start
        cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)    # the services, once waited for
        cpu_s = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
        rows = []
        for vid in range(1, vehicles + 1):
            d = out / f"vehicle-{vid}"
            summary = json.loads((d / "summary.json").read_text())
            stats = json.loads((d / "plant.log").read_text().split("run stats ", 1)[1].splitlines()[0])
            rows.append({"vehicle": vid, "samples": stats["samples"], "ground_missed": summary["samples_missed"],
                         "late_answers": stats["late_answers"], "latency_median_us": stats["answer_latency_median_us"],
                         "latency_p99_us": stats["answer_latency_p99_us"], "run_state": summary["run_state"]})
    p99 = [r["latency_p99_us"] for r in rows]
    result = {"vehicles": vehicles, "duration_s": duration, "rate_hz": 50, "wall_s": round(wall, 1),
              "exit_codes_nonzero": {k: v for k, v in codes.items() if v != 0},
              "samples_total": sum(r["samples"] for r in rows),
              "ground_missed_total": sum(r["ground_missed"] for r in rows),
              "late_answers_total": sum(r["late_answers"] for r in rows),
              "late_answer_pct": round(100 * sum(r["late_answers"] for r in rows) / sum(r["samples"] for r in rows), 3),
              "cpu_s": round(cpu_s, 1), "cores": os.cpu_count(),
              "cpu_ms_per_vehicle_sample": round(1000 * cpu_s / sum(r["samples"] for r in rows), 2),
              "vehicles_the_cores_can_fly_at_50hz": round(os.cpu_count() * 1000 / (50 * 1000 * cpu_s / sum(
                  r["samples"] for r in rows)), 1),
              "latency_p99_us": {"median_over_vehicles": float(np.median(p99)), "worst_vehicle": float(max(p99))},
              "loadavg_before": load0, "loadavg_after": os.getloadavg(), "per_vehicle": rows}
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
