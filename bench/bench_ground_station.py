"""The telemetry rate the ground station sustains without dropping samples, and its CPU share.

A real ground-station process (`ftc ground` with one --vehicle per extra vehicle) on a Zenoh
router; this script publishes, for N vehicles at once, what a flying stack publishes per sample
(the plant's state: HIL_STATE_QUATERNION + ODOMETRY + surfaces; the FCC's status; the detector's
residuals) at 50 Hz of wall time, for a fixed number of samples, then each vehicle's
run-finished status. Reported per N: the rate offered (vehicles × samples/s actually published),
the samples the ground station recorded and missed (its own count, summary.json), and its CPU
share (user + system time from /proc over the publishing wall time; 100 % = one core).

    .venv/bin/python bench/bench_ground_station.py [--vehicles 1,5,10,20] [--samples 1000]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ftc_bus import keys, messages, session
from ftc_bus.codec import Codec
from ftc_bus.messages import DETECTOR_RESIDUALS, FCC_STATUS, PlantState, RunStatus
from ftc_stack.launcher import free_loopback_port
from ftc_stack.scenario import variant_text

RATE_HZ = 50.0
CLK_TCK = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK          # utime + stime


def fly(n: int, samples: int, work: Path) -> dict:
    period_usec = int(1e6 / RATE_HZ)
    paths = []
    for vid in range(1, n + 1):
        path = work / f"v{vid}.toml"
        # the shipped scenario's damage (at 30 s) stays inside the run; nobody flies it here
        path.write_text(variant_text(vehicle_id=vid, period_s=1 / RATE_HZ, duration_s=max(60.0, samples / RATE_HZ)))
        paths.append(path)
    hub = f"tcp/127.0.0.1:{free_loopback_port()}"
    router = session.open_session(session.BusConfig("router", listen=[hub]).validate())
    bus_config = session.write_peer_config(work / "bus.json", hub)
    out = work / f"gs{n}"
    cmd = [sys.executable, "-m", "ftc_stack.cli", "ground", "--scenario", str(paths[0]), "--out", str(out),
           "--bus-config", bus_config, "--log-level", "warning"]
    for p in paths[1:]:
        cmd += ["--vehicle", str(p)]
    gs = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=open(work / f"gs{n}.log", "w"))
    try:
        codecs = {vid: Codec(vid, messages.COMP_PLANT) for vid in range(1, n + 1)}
        pubs = {}
        for vid in codecs:
            for key in (keys.state(vid), keys.fcc_status(vid), keys.residuals(vid), keys.run_status(vid)):
                pubs[key] = router.declare_publisher(key)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:                # the ground station's subscribers are up
            tokens = {str(r.ok.key_expr) for r in router.liveliness().get("ftc/*/alive/ground_station", timeout=1.0)
                      if r.ok is not None}
            if len(tokens) == n:
                break
        x0 = np.array([150.0, 5.0, 0.0, 0.03, 0.0, 0.0, 0.0, 0.0, 0.0])
        cpu0, wall0 = cpu_s(gs.pid), time.monotonic()
        for k in range(samples):
            t_usec = k * period_usec
            for vid, codec in codecs.items():
                state = PlantState.from_vector(t_usec, x0 + 0.01 * np.sin(0.1 * k + vid), airspeed_ftps=150.0)
                pubs[keys.state(vid)].put(messages.encode_state(codec, state))
                pubs[keys.fcc_status(vid)].put(FCC_STATUS.encode(codec, t_usec, {"theta_norm": 1.0, "channels": 2}))
                pubs[keys.residuals(vid)].put(DETECTOR_RESIDUALS.encode(codec, t_usec, {"healthy_statistic": 0.1}))
            lag = wall0 + (k + 1) / RATE_HZ - time.monotonic()
            if lag > 0:
                time.sleep(lag)
        wall = time.monotonic() - wall0
        time.sleep(0.5)                                      # what is still queued reaches the ground station
        cpu = cpu_s(gs.pid) - cpu0
        for vid, codec in codecs.items():
            pubs[keys.run_status(vid)].put(messages.encode_run_status(codec, RunStatus(
                (samples - 1) * period_usec, period_usec, samples, 0, codec.messages.FTC_RUN_STATE_FINISHED,
                codec.messages.FTC_CLOCK_MODE_REALTIME)))
        gs.wait(timeout=120)
    finally:
        if gs.poll() is None:
            gs.kill()
        router.close()
    summaries = [json.loads((out / ("summary.json" if n == 1 else f"vehicle-{vid}/summary.json")).read_text())
                 for vid in range(1, n + 1)]
    return {"vehicles": n, "offered_per_s": n * samples / wall, "published_s": wall,
            "received": sum(s["samples_received"] for s in summaries),
            "missed": n * samples - sum(s["samples_received"] for s in summaries),
            "cpu_share": cpu / wall}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vehicles", default="1,5,10,20")
    parser.add_argument("--samples", type=int, default=1000, help="per vehicle (at 50 Hz: 20 s)")
    args = parser.parse_args()
    print("| vehicles | samples/s offered | received | missed | ground-station CPU (1 core = 100 %) |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for n in [int(v) for v in args.vehicles.split(",")]:
            r = fly(n, args.samples, Path(tmp))
            print(f"| {r['vehicles']} | {r['offered_per_s']:.0f} | {r['received']} | {r['missed']} | "
                  f"{100 * r['cpu_share']:.0f} % |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
