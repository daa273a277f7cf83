"""Lockstep speed and real-time latency of the four-process stack, against a bare Zenoh baseline.

Measured in one run, on this machine:
  1. floor: a bare Zenoh ping-pong between two Python processes (same embedded peer config,
     payload the size of a state sample): round-trip median and p99;
  2. cost per sample of each part, in-process: plant step, MRAC update, detector update, codec
     (encode + decode of the state bundle and of the command), and one Zenoh hop (half the floor);
  3. the full four-process loop in lockstep at T = 0.02 s: simulated seconds per wall second and
     the lockstep cycle, as a ratio to the ping-pong round trip (goal: within 3x); the same with
     the plant waiting for the FCC alone, and the four processes on the nonlinear GTM
     (flight_gtm.toml: realistic actuators, the whole detector bank, T = 0.03 s);
  4. real time at 50 Hz for 60 s: FCC answer latency median and p99, deadline misses; beside it
     the same bare ping-pong paced at 50 Hz (idle between pings, as in real time): its own tail.

    .venv/bin/python bench/bench_lockstep.py [--quick] [--out docs/results/bench_lockstep.json]
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ftc_bus import messages, session  # noqa: E402
from ftc_bus.codec import Codec  # noqa: E402
from ftc_stack import scenario as scenario_mod  # noqa: E402
from ftc_stack.launcher import Stack, free_loopback_port  # noqa: E402

from timing import report  # noqa: E402  (bench/timing.py)


STACK_RUN_TIMEOUT_S = 240.0     # one stack run (the longest takes ≈ 70 s on this machine)
GNU_TIME = "/usr/bin/time"      # around each service, for its CPU time (Debian's `time` package)


def echo(hub: str) -> None:
    """Child process: answer every ping with the same payload."""
    s = session.open_session(session.embedded(is_hub=True, hub=hub))
    pub = s.declare_publisher("bench/pong", express=True)
    sub = s.declare_subscriber("bench/ping", lambda sample: pub.put(sample.payload))
    try:
        sys.stdin.read()          # until the parent closes our stdin
    finally:
        sub.undeclare()
        pub.undeclare()
        s.close()


def ping_pong(n: int, payload: bytes, period_s: float = 0.0) -> tuple[np.ndarray, float]:
    """Round trips [µs] to an echo process, and this process's CPU per round trip [µs] (one put and
    one delivery through a queue: what every message costs a service before its own work); with
    period_s > 0, one ping per period (idle between, as in real time), else back to back."""
    hub = f"tcp/127.0.0.1:{free_loopback_port()}"
    child = subprocess.Popen([sys.executable, __file__, "--echo", hub], stdin=subprocess.PIPE,
                             stdout=subprocess.DEVNULL)
    s = session.open_session(session.embedded(is_hub=False, hub=hub))
    q: queue.SimpleQueue = queue.SimpleQueue()
    sub = s.declare_subscriber("bench/pong", lambda sample: q.put(None))
    pub = s.declare_publisher("bench/ping", express=True)
    rtt = []
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:          # wait for the route
            pub.put(payload)
            try:
                q.get(timeout=0.2)
                break
            except queue.Empty:
                pass
        warm_up = min(200, n)                       # back to back, then the n measured
        for i in range(warm_up + n):
            if i == warm_up:
                start, cpu0 = time.monotonic(), os.times()
            t0 = time.perf_counter()
            pub.put(payload)
            q.get(timeout=5)
            if i >= warm_up:
                rtt.append(time.perf_counter() - t0)
                if period_s > 0:
                    time.sleep(max(0.0, start + (i - warm_up + 1) * period_s - time.monotonic()))
        cpu1 = os.times()
    finally:
        sub.undeclare()
        pub.undeclare()
        s.close()
        child.stdin.close()
        try:
            child.wait(timeout=10)
        except subprocess.TimeoutExpired:       # never leave it behind (it would hold our stderr open)
            child.kill()
            child.wait()
            raise RuntimeError("the echo process did not exit within 10 s of its stdin's end") from None
    cpu_us = (cpu1.user - cpu0.user + cpu1.system - cpu0.system) / n * 1e6
    return np.array(rtt) * 1e6, cpu_us


def per_part_costs(sc, n: int) -> dict:
    """Microseconds per sample of each pure part, stepping the real cores."""
    from detector_service.core import DamageDetector
    from fcc_service.mrac import DiscreteMRAC
    from plant_service.core import PlantCore
    from plant_service.faults import FaultManager
    from plant_service.trim import model_for, operating_point

    model = model_for(sc.plant_config())
    op = operating_point(model)
    plant = PlantCore(model, FaultManager(model.damage_cases))
    mrac = DiscreteMRAC(op.A, op.B, op.C, list(op.design.kp_leading_minor_signs), sc.fcc)
    det = DamageDetector(op, sc.detector)
    codec = Codec(1, messages.COMP_PLANT)
    x0 = op.x0.copy()
    cost = {k: 0.0 for k in ("plant_step", "mrac_update", "detector_update", "codec_state", "codec_command")}
    for k in range(n):
        t0 = time.perf_counter()
        state = plant.sample()
        t1 = time.perf_counter()
        state = messages.decode_state_payload(codec, messages.encode_state(codec, state))
        t2 = time.perf_counter()
        step = mrac.step(state.vector() - x0, sc.reference.at(k * sc.period_s))
        t3 = time.perf_counter()
        cmd = messages.ActuatorCommand(state.time_usec, elevator_deg=float(step.du[0]), rudder_deg=float(step.du[1]))
        cmd = messages.decode_actuators(codec.decode(messages.encode_actuators(codec, cmd, True)))
        t4 = time.perf_counter()
        det.step(state.vector() - x0, step.du)
        t5 = time.perf_counter()
        plant.advance(np.array([cmd.elevator_deg, cmd.rudder_deg]))
        t6 = time.perf_counter()
        cost["plant_step"] += (t1 - t0) + (t6 - t5)
        cost["codec_state"] += t2 - t1
        cost["mrac_update"] += t3 - t2
        cost["codec_command"] += t4 - t3
        cost["detector_update"] += t5 - t4
    return {k: v / n * 1e6 for k, v in cost.items()}


def demo(duration_s: float, base: Path | None = None, **overrides) -> str:
    """A scenario (the demo by default) flown for duration_s, its wing-tip damage at 30 s or, in a
    shorter run, half-way."""
    return scenario_mod.variant_text(base, duration_s=duration_s, **{"[faults]__at_s": min(30.0, duration_s / 2)},
                                     **overrides)


def stack_stats(text: str, services=("plant", "fcc", "detector", "ground"), cpu: bool = False) -> dict:
    """The plant's run stats of one stack run; with cpu, also each service's CPU time [s] (user +
    system, GNU time around each process: stats["cpu_s"], empty without /usr/bin/time)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.toml"
        path.write_text(text)
        timed = cpu and Path(GNU_TIME).exists()
        wrap = {s: [GNU_TIME, "-o", str(Path(tmp) / f"cpu_{s}"), "-f", "%U %S"] for s in services} if timed else {}
        stack = Stack(str(path), Path(tmp) / "run", log_level="info", services=services, wrap=wrap)
        try:
            stack.start()
            codes = stack.wait(timeout_s=STACK_RUN_TIMEOUT_S)
        finally:
            stack.stop()
        log = (Path(tmp) / "run" / "plant.log").read_text()
        summary = json.loads((Path(tmp) / "run" / "summary.json").read_text()) if "ground" in services else {}
        cpu_s = {s: sum(map(float, (Path(tmp) / f"cpu_{s}").read_text().split()[-2:])) for s in wrap}
    match = re.search(r"run stats (\{.*\})", log)
    if not match or any(codes.values()):
        raise RuntimeError(f"stack run failed: exit codes {codes}\n{log[-2000:]}")
    stats = json.loads(match.group(1))
    stats["samples_missed_by_ground_station"] = summary.get("samples_missed")
    stats["cpu_s"] = cpu_s
    return stats


def cpu_per_sample_us(long: dict, short: dict) -> dict:
    """Each service's CPU per sample [µs] in the steady state: the difference of a long and a short
    run of the same stack (which takes out the start-up), over the difference of their samples."""
    samples = long["samples"] - short["samples"]
    return {s: round((long["cpu_s"][s] - short["cpu_s"][s]) / samples * 1e6) for s in long["cpu_s"]}


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--echo", help=argparse.SUPPRESS)
    parser.add_argument("--quick", action="store_true", help="shorter runs (smoke test of the benchmark)")
    parser.add_argument("--out", type=Path, help="also write the result here, with the command and commit that made it")
    args = parser.parse_args()
    if args.echo:
        echo(args.echo)
        return 0
    sc = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO)
    state_payload = messages.encode_state(Codec(1, messages.COMP_PLANT), messages.PlantState.from_vector(0, [1.0] * 9))
    t0 = time.monotonic()
    progress = lambda text: print(f"bench: {time.monotonic() - t0:6.1f} s {text}", file=sys.stderr, flush=True)  # noqa: E731
    progress("ping-pong back to back")
    rtt, cpu_per_round_trip_us = ping_pong(1000 if args.quick else 5000, state_payload)
    progress("ping-pong at 50 Hz")
    rtt_idle, _ = ping_pong(50 if args.quick else 3000, state_payload, period_s=sc.period_s)
    progress("per-part costs")
    parts = per_part_costs(sc, 300 if args.quick else 3000)
    progress("lockstep runs")
    lock_s = 3.0 if args.quick else 90.0
    lockstep = stack_stats(demo(lock_s), cpu=not args.quick)
    # the same stack's start-up, to take out of its CPU times (a quick run is too short to measure it)
    lockstep_short = None if args.quick else stack_stats(demo(0.2), cpu=True)
    # no observers: a ground station not waited for may come up after a short run has ended
    lockstep_fcc_only = stack_stats(demo(lock_s, lockstep__participants=[]), services=("plant", "fcc"))
    gtm = stack_stats(demo(lock_s, Path(scenario_mod.DEFAULT_SCENARIO).with_name("flight_gtm.toml")))
    progress("real-time run")
    realtime = stack_stats(demo(3.0 if args.quick else 60.0, clock="realtime"))
    rtt_median = float(np.median(rtt))
    cycle_us = lockstep["wall_s"] / lockstep["samples"] * 1e6
    cycle_fcc_only_us = lockstep_fcc_only["wall_s"] / lockstep_fcc_only["samples"] * 1e6
    cycle_gtm_us = gtm["wall_s"] / gtm["samples"] * 1e6
    result = {
        "zenoh_ping_pong_us": {"median": rtt_median, "p99": float(np.percentile(rtt, 99)),
                               "payload_bytes": len(state_payload),
                               "cpu_per_round_trip_one_side": cpu_per_round_trip_us},
        "per_sample_cost_us": {**{k: round(v, 1) for k, v in parts.items()}, "zenoh_hop": round(rtt_median / 2, 1)},
        "lockstep_four_processes": {"sim_s_per_wall_s": lockstep["sim_s_per_wall_s"], "cycle_us": cycle_us,
                                    "cycle_over_round_trip": cycle_us / rtt_median,
                                    "fcc_answer_median_us": lockstep["answer_latency_median_us"],
                                    "samples_missed": lockstep["samples_missed_by_ground_station"],
                                    # the loop is CPU-bound when their sum over the cores nears the cycle
                                    "cpu_per_sample_us": lockstep_short and cpu_per_sample_us(lockstep,
                                                                                              lockstep_short)},
        "lockstep_waiting_for_fcc_only": {"sim_s_per_wall_s": lockstep_fcc_only["sim_s_per_wall_s"],
                                          "cycle_us": cycle_fcc_only_us,
                                          "cycle_over_round_trip": cycle_fcc_only_us / rtt_median},
        "lockstep_four_processes_gtm": {"sim_s_per_wall_s": gtm["sim_s_per_wall_s"], "cycle_us": cycle_gtm_us,
                                        "cycle_over_round_trip": cycle_gtm_us / rtt_median,
                                        "fcc_answer_median_us": gtm["answer_latency_median_us"],
                                        "samples_missed": gtm["samples_missed_by_ground_station"]},
        "zenoh_ping_pong_at_50Hz_us": {"median": float(np.median(rtt_idle)),
                                       "p99": float(np.percentile(rtt_idle, 99)), "max": float(rtt_idle.max()),
                                       "over_18ms": int((rtt_idle > 18_000).sum()), "pings": len(rtt_idle)},
        "realtime_50Hz": {"duration_s": realtime["samples"] * sc.period_s,
                          "fcc_answer_latency_median_us": realtime["answer_latency_median_us"],
                          "fcc_answer_latency_p99_us": realtime["answer_latency_p99_us"],
                          "deadline_misses": realtime["late_answers"], "samples": realtime["samples"]},
    }
    report(result, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
