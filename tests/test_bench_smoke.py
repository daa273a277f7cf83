"""The benchmarks still run (short versions; no timing is asserted here, that is bench/'s job)."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(script: str) -> dict:
    out = subprocess.run([sys.executable, str(ROOT / "bench" / script), "--quick"], capture_output=True, text=True,
                         timeout=600, check=True).stdout
    return json.loads(out[out.index("{"):])


def test_plant_benchmark_runs():
    result = run("bench_plant.py")
    assert result["gtm_sim_s_per_wall_s"] > 0 and result["gtm_time_share_pct"]


def test_lockstep_benchmark_runs():
    result = run("bench_lockstep.py")
    assert result["lockstep_four_processes"]["samples_missed"] == 0
    assert result["realtime_50Hz"]["samples"] > 0 and result["zenoh_ping_pong_us"]["median"] > 0


def test_campaign_benchmark_runs():
    result = run("bench_campaign.py")
    assert result["same_numbers"] and [r["exit_code"] for r in result["runs"]] == [0, 0]


def test_mrac_benchmark_runs():
    result = run("bench_mrac.py")
    assert all(v["median_us"] > 0 for v in result.values()) and len(result) == 10
    assert any(name.startswith("checkpoint save") for name in result)


def test_detector_benchmark_runs():
    result = run("bench_detector.py")
    assert len(result) == 3 and all(part["median_us"] > 0 for v in result.values() for part in v.values())
    gtm = next(v for name, v in result.items() if "GTM" in name)
    assert {"damage detector", "actuator monitor, healthy", "actuator monitor, every servo watched"} <= set(gtm)


def test_soak_benchmark_runs():
    result = run("soak.py")
    assert result["vehicles"] == 2 and result["ground_missed_total"] == 0 and not result["exit_codes_nonzero"]
    assert result["latency_p99_us"]["worst_vehicle"] > 0


def test_fault_tolerance_benchmark_runs():
    result = run("bench_fault_tolerance.py")
    assert result["kills"] == 1 and result["runs"][0]["hold_samples_after_last_answer"] <= 2
