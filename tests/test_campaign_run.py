"""`ftc campaign run` end to end: real service processes on one Zenoh bus (the runner's router),
faults sent as bus commands, several scenarios at once under their own vehicle ids."""

import json
import re
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ftc_bus import dialect
from ftc_stack import offline
from ftc_stack.campaign import spec

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "campaigns" / "example.toml"
M = dialect.load()
LINEAR = """
[campaign]
name = "{name}"
parallel = 1
[defaults]
model = "linear"
period_s = 0.02
duration_s = {duration}
[defaults.reference]
theta = [[0.0698, 0.1, 0.0]]
psi = [[-0.1396, 0.15, 0.0]]
[defaults.fcc]
gamma_fraction = 0.3
[defaults.detector.damage]
healthy_threshold = 0.0046
damaged_threshold = 0.05
"""


def campaign(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "ftc_stack.cli", "campaign", "run", *map(str, args), "--no-progress"],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def measured(report: dict) -> str:
    """What must not depend on scheduling: everything but the run's wall time and vehicle id."""
    keep = ("name", "status", "metrics", "expectations", "injections")
    return json.dumps([{k: s.get(k) for k in keep} for s in report["scenarios"]], sort_keys=True)


@pytest.fixture(scope="module")
def example_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign")
    runs = {}
    for parallel in (3, 1):
        proc = campaign(EXAMPLE, "--out", out / f"p{parallel}", "--parallel", parallel)
        runs[parallel] = (proc, out / f"p{parallel}")
    return runs


@pytest.mark.slow
def test_the_example_campaign_passes_with_a_report(example_runs):
    proc, out = example_runs[3]
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["passed"] and report["counts"]["passed"] == 3
    assert report["timing"]["parallel"] == 3
    assert len({s["run"]["vehicle_id"] for s in report["scenarios"]}) == 3      # one bus, own vehicle ids
    md = (out / "report.md").read_text()
    assert "| 0 | linear wing-tip loss [adaptive] | passed |" in md and "## Adaptive vs fixed-gain" in md
    made = report["made"]                                       # the command and commit that made it
    assert made["command"].startswith("ftc campaign run ") and "example.toml" in made["command"]
    assert re.fullmatch(r"[0-9a-f]{7}(-dirty)?", made["commit"]) and f"Made by `{made['command']}`" in md
    for s in report["scenarios"]:
        d = out / s["dir"]
        assert (d / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (d / "plot.png").stat().st_size > 20_000
        assert (d / "flight.rrd").stat().st_size > 10_000
        assert "[[faults]]" not in (d / "scenario.toml").read_text()      # faults come over the bus only
        assert all(i["result"] == M.MAV_RESULT_ACCEPTED for i in s["injections"])
    assert (out / "compare-linear-wing-tip-loss.png").exists()
    gtm = report["scenarios"][2]
    assert [(i["time_s"], i["command"]) for i in gtm["injections"]] == [
        (4.0, M.MAV_CMD_INJECT_FAILURE), (6.0, M.FTC_CMD_SET_WIND), (8.0, M.FTC_CMD_SET_WIND)]
    adaptive, fixed = report["scenarios"][:2]
    assert adaptive["metrics"]["detection_delay_s"] <= 5.0 and adaptive["metrics"]["isolated"] == "DAMAGE"
    # the comparison says something: the fixed-gain loop tracks worse after the damage
    after = "tracking_rms_after_fault_deg"
    assert fixed["metrics"][after]["psi"] > 3 * adaptive["metrics"][after]["psi"]


@pytest.mark.slow
def test_same_file_same_numbers_sequential_or_parallel(example_runs):
    reports = [json.loads((out / "report.json").read_text()) for _, out in example_runs.values()]
    assert measured(reports[0]) == measured(reports[1])


@pytest.mark.slow
def test_an_unreachable_dask_scheduler_is_a_configuration_error_before_any_flight(tmp_path):
    """Exit 2 naming the address (no traceback); the connection is the only part under that rule,
    not the flights (their failures are the campaign's: exit 1)."""
    env = {**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"}
    proc = subprocess.run([sys.executable, "-m", "ftc_stack.cli", "campaign", "run", str(EXAMPLE), "--out",
                           str(tmp_path / "c"), "--dask", "tcp://127.0.0.1:9"],
                          capture_output=True, text=True, timeout=120, cwd=ROOT, env=env)
    assert proc.returncode == 2, proc.stderr
    assert "the Dask cluster at tcp://127.0.0.1:9" in proc.stderr and "Traceback" not in proc.stderr
    assert not list((tmp_path / "c").glob("*/"))          # no scenario was flown


def test_a_campaign_on_a_two_worker_dask_cluster_equals_the_serial_run(example_runs, tmp_path):
    proc = campaign(EXAMPLE, "--out", tmp_path / "dask", "--dask", "local:2")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    on_cluster = json.loads((tmp_path / "dask" / "report.json").read_text())
    serial = json.loads((example_runs[1][1] / "report.json").read_text())
    assert measured(on_cluster) == measured(serial)
    assert len({s["worker"] for s in on_cluster["scenarios"]}) == 2          # both workers flew
    assert all((tmp_path / "dask" / s["dir"] / "plot.png").exists() for s in on_cluster["scenarios"])
    assert "2 workers" in proc.stdout


@pytest.mark.slow
def test_a_fault_sent_over_the_bus_lands_on_the_same_sample_as_the_plants_own_schedule(example_runs):
    """The runner holds the plant at the sample boundary: the damage over the bus gives the numbers
    the offline loop (same cores, same MAVLink encoding, damage scheduled inside the plant) gives."""
    _, out = example_runs[1]
    cs = spec.load(EXAMPLE).scenarios[0]
    tel = np.load(out / "000-linear-wing-tip-loss-adaptive" / "telemetry.npz")
    ref = offline.run(cs.scenario, detector=False)
    e_bus = tel["tracking/e_psi_deg/v"][:-1]          # the bus run also answers the closing sample t = duration
    e_offline = np.degrees(ref.e[:, 1]).astype(np.float32)
    assert e_bus.shape == e_offline.shape
    np.testing.assert_allclose(e_bus, e_offline, rtol=1e-4, atol=1e-9)
    # a one-sample shift of the damage would show: the error jumps at the damage
    after = int(25.0 / 0.02)
    assert np.abs(e_offline[after + 1:after + 50]).max() > 5 * np.abs(e_offline[after - 50:after]).max()


@pytest.mark.slow
def test_an_unmeetable_expectation_exits_non_zero_and_is_named(tmp_path):
    path = tmp_path / "strict.toml"
    path.write_text(LINEAR.format(name="strict", duration=6.0) + """
[[scenarios]]
name = "perfect tracking"
[scenarios.expect]
finished = true
tracking_rms_deg = 1e-9
""")
    proc = campaign(path, "--out", tmp_path / "out")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "FAILED  perfect tracking: tracking_rms_deg (expected 1e-09" in proc.stdout
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    [scenario] = report["scenarios"]
    assert scenario["status"] == "failed"
    assert [(e["name"], e["passed"]) for e in scenario["expectations"]] == [("finished", True),
                                                                            ("tracking_rms_deg", False)]


def test_a_malformed_campaign_is_rejected_before_anything_flies(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(LINEAR.format(name="bad", duration=5.0) + "[[scenarios]]\nname = 'x'\n[[scenarios.faults]]\n"
                    "kind = 'damage'\ncase = 1\nat_s = 9.0\n")
    proc = campaign(path, "--out", tmp_path / "out")
    assert proc.returncode == 2
    assert f"{path}:22: scenarios[0].faults[0].at_s: must be within the run [0, 5.0] s, got 9.0" in proc.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_keeps_finished_results(tmp_path):
    path = tmp_path / "long.toml"
    path.write_text(LINEAR.format(name="long", duration=4.0) + """
[[scenarios]]
name = "short"
[[scenarios]]
name = "endless"
duration_s = 3000.0
""")
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "ftc_stack.cli", "campaign", "run", str(path), "--out", str(out),
                             "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        deadline = time.monotonic() + 120
        for line in proc.stdout:
            if line.startswith("[1/2]") or time.monotonic() > deadline:
                break
        time.sleep(3.0)                      # the second scenario is flying
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, rest
    report = json.loads((out / "report.json").read_text())
    assert [s["status"] for s in report["scenarios"]] == ["passed", "interrupted"]
    assert report["interrupted"] and "metrics" in report["scenarios"][0]
    leftovers = subprocess.run(["pgrep", "-f", str(out)], capture_output=True, text=True).stdout.split()
    assert leftovers == [], f"orphan service processes {leftovers}"
    assert os.path.exists(out / "report.md")


@pytest.mark.slow
def test_a_campaign_flies_on_an_existing_bus_given_by_config(tmp_path):
    """--bus-config: the runner and every service join a running Zenoh router instead of the
    runner's own (here a router-mode session in another process, as zenohd would be)."""
    from ftc_stack.launcher import free_loopback_port
    endpoint = f"tcp/127.0.0.1:{free_loopback_port()}"
    router = subprocess.Popen([sys.executable, "-c", (
        "import json, sys, zenoh\n"
        "c = zenoh.Config()\n"
        "c.insert_json5('mode', '\"router\"')\n"
        "c.insert_json5('scouting/multicast/enabled', 'false')\n"
        f"c.insert_json5('listen/endpoints', json.dumps(['{endpoint}']))\n"
        "s = zenoh.open(c)\n"
        "print('up', flush=True)\n"
        "sys.stdin.read()\n"
        "s.close()\n")], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert router.stdout.readline().strip() == "up"
        config = tmp_path / "bus.json"
        config.write_text(json.dumps({"mode": "peer", "connect": [endpoint], "listen": ["tcp/127.0.0.1:0"]}))
        path = tmp_path / "c.toml"
        path.write_text(LINEAR.format(name="on-router", duration=4.0) + """
[[scenarios]]
name = "wing tip"
[[scenarios.faults]]
kind = "damage"
case = 1
at_s = 2.0
""")
        proc = campaign(path, "--out", tmp_path / "out", "--bus-config", config)
    finally:
        router.stdin.close()
        router.wait(timeout=30)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    [scenario] = json.loads((tmp_path / "out" / "report.json").read_text())["scenarios"]
    assert scenario["injections"][0]["result"] == M.MAV_RESULT_ACCEPTED
    assert scenario["metrics"]["samples_recorded"] == 201
    assert not (tmp_path / "out" / "bus.json").exists()          # no router of its own


@pytest.mark.slow
def test_the_continuous_time_laws_fly_over_the_bus_as_offline_and_are_scored_on_the_truth(tmp_path):
    """FCC variants through real processes: the chapter-3/4 and chapter-6 laws' numbers over the bus
    equal the bus-free loop's, and the report compares them with the fixed-gain baseline on the
    FCC's own error and on the simulator's truth (SIM_STATE), which a sensor bias separates."""
    path = tmp_path / "variant.toml"
    path.write_text(LINEAR.format(name="variant", duration=12.0) + """
[defaults.fcc.sensor]
known_signals = ["theta_rad:1", "psi_rad:1"]
theta_ky0 = 1.0
theta_ky_lower = 0.5
[[scenarios]]
name = "pitch sensor bias"
controllers = ["fixed", "continuous", "sensor"]
[[scenarios.faults]]
kind = "sensor"
channel = "theta_rad"
bias = 0.01
at_s = 6.0
""")
    proc = campaign(path, "--out", tmp_path / "out")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    row = report["controllers"]["pitch sensor bias"]
    for law in ("continuous", "sensor"):
        assert row[law]["status"] == "passed" and row[law]["ratio_after_fault_over_fixed"] > 0
        assert row[law]["true_ratio_after_fault_over_fixed"] > 0
    # the fixed gains track the biased sensor: their own error is small, the true one is the bias
    fixed = row["fixed"]
    assert fixed["true_rms_after_fault_deg"]["theta"] > 0.3 > 3 * fixed["rms_after_fault_deg"]["theta"]
    assert "RMS true e after fault" in (tmp_path / "out" / "report.md").read_text()
    for law in ("continuous", "sensor"):
        cs = next(s for s in spec.load(path).scenarios if s.controller == law)
        tel = np.load(tmp_path / "out" / f"{cs.index:03d}-pitch-sensor-bias-{law}" / "telemetry.npz")
        run = offline.run(cs.scenario, detector=False)
        e_offline = np.degrees(run.e[:, 0]).astype(np.float32)
        np.testing.assert_allclose(tel["tracking/e_theta_deg/v"][:-1], e_offline, rtol=1e-4, atol=1e-9)
        assert np.abs(e_offline).max() > 1e-3                   # a flight that tracks something
        np.testing.assert_allclose(tel["truth/theta_deg/v"][:-1], np.degrees(run.truth[:, 1]), rtol=1e-5)
        # the truth is not the sensors' view once the bias is on
        assert abs(tel["truth/theta_deg/v"][-1] - tel["outputs/theta_deg/v"][-1]) > 0.5
