"""The benchmarks still run (short versions; no timing is asserted here, that is bench/'s job)."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_S = 270          # inside pytest's 300 s, so a stuck benchmark fails here with its own progress lines


def run(script: str) -> dict:
    """The benchmark's JSON result. It runs in a process group of its own: on a time-out every
    process it started is killed (none is left holding our pipes), and the failure shows its stderr."""
    proc = subprocess.Popen([sys.executable, str(ROOT / "bench" / script), "--quick"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        pytest.fail(f"{script} --quick still running after {TIMEOUT_S} s; its stderr:\n{err[-4000:]}")
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)       # whatever it left behind
        except ProcessLookupError:
            pass
    assert proc.returncode == 0, f"{script} --quick exited {proc.returncode}; its stderr:\n{err[-4000:]}"
    return json.loads(out[out.index("{"):])


def test_plant_benchmark_runs():
    result = run("bench_plant.py")
    speeds = result["sim_s_per_wall_s_median"]
    assert speeds["gtm_ideal_100Hz"] > 0 and speeds["gtm_realistic_flight"] > 0
    assert result["numpy_oracle_ideal_100Hz_sim_s_per_wall_s"] > 0
    assert result["offline_loop"]["realtime_factor"] > 0 and result["offline_loop"]["profile_share_pct"]


def test_codec_benchmark_runs():
    result = run("bench_codec.py")
    assert result["encode + decode median_us"] > 0 and result["bundle_bytes"] > 400


@pytest.mark.slow
def test_lockstep_benchmark_runs():
    result = run("bench_lockstep.py")
    assert result["lockstep_four_processes"]["samples_missed"] == 0
    assert result["realtime_50Hz"]["samples"] > 0 and result["zenoh_ping_pong_us"]["median"] > 0


@pytest.mark.slow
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


@pytest.mark.slow
def test_soak_benchmark_runs():
    result = run("soak.py")
    assert result["vehicles"] == 2 and result["ground_missed_total"] == 0 and not result["exit_codes_nonzero"]
    assert result["latency_p99_us"]["worst_vehicle"] > 0


@pytest.mark.slow
def test_fault_tolerance_benchmark_runs():
    result = run("bench_fault_tolerance.py")
    assert result["kills"] == 1 and result["runs"][0]["hold_samples_after_last_answer"] <= 2
