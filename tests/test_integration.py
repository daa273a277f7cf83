"""The four services as real OS processes over a real Zenoh session on loopback (real MAVLink bytes).

One lockstep run of the shipped scenario (90 s of sim time, wing-tip damage at 30 s) is checked
for tracking, alerts, lost samples and the Rerun recording; a second run, with a hostile publisher
spraying malformed frames on the vehicle's keys, must give identical numbers; a run whose FCC or
detector freezes must end with a time-out alert instead of a hang; a killed and restarted detector
must leave the loop's numbers untouched.
"""

import json
import os
import signal
import threading
import time

import numpy as np
import pytest

from ftc_bus import keys, messages, session
from ftc_bus.codec import Codec
from ftc_stack import scenario as scenario_mod
from ftc_stack.launcher import Stack
from ground_station.alert_history import AlertHistory
from ground_station.dashboard import vehicle_view
from tests.conftest import scenario_text

SC = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO)
AMPLITUDE_DEG = np.degrees(SC.reference.amplitude())
TRANSIENT_S = (30.0, 60.0)     # documented transient window after the damage, excluded from the bound
RUN_TIMEOUT_S = 240


def run_stack(out_dir, scenario_path=None, during=None, ground_args=()):
    stack = Stack(str(scenario_path or scenario_mod.DEFAULT_SCENARIO), out_dir, ground_args=ground_args)
    try:
        stack.start()
        if during is not None:
            during(stack)
        codes = stack.wait(timeout_s=RUN_TIMEOUT_S)
    finally:
        stack.stop()
    summary = json.loads((out_dir / "summary.json").read_text())
    telemetry = dict(np.load(out_dir / "telemetry.npz"))
    return codes, summary, telemetry


EARLIER_ALERT = messages.Alert(time_usec=5_000_000, onset_usec=4_000_000, alert_id=1, severity=2, kind=1, state=1,
                               source="detector.effect", component=3, text="DAMAGE rudder, an earlier flight")


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    """The demo flight; its ground station opens an alert history that an earlier ground station
    wrote (one condition, acknowledged), as a restarted one does."""
    out = tmp_path_factory.mktemp("run1")
    earlier = AlertHistory(out / "history.sqlite")
    earlier.acknowledge(earlier.record(SC.vehicle_id, EARLIER_ALERT, wall=1.0), "earlier operator", wall=2.0)
    earlier.close()
    return (out,) + run_stack(out, ground_args=("--alert-db", str(out / "history.sqlite")))


@pytest.mark.slow
def test_every_service_finished_and_no_sample_was_lost(first_run):
    _, codes, summary, telemetry = first_run
    assert codes == {"plant": 0, "fcc": 0, "detector": 0, "ground": 0}
    assert summary["run_state"] == "finished"
    # states at t = 0, T, …, duration: samples + 1, the last one closing the final interval
    assert summary["samples_received"] == SC.samples + 1 and summary["samples_missed"] == 0
    # the detector saw every sample too: one residual per interval (x(k) with the surfaces held after it)
    assert len(telemetry["detector/healthy_statistic/t"]) == SC.samples
    assert len(telemetry["outputs/theta_ref_deg/t"]) == SC.samples + 1


@pytest.mark.slow
def test_exactly_one_damage_alert_and_none_before_the_damage(first_run):
    _, _, summary, _ = first_run
    m = Codec(1, 1).messages
    alerts = summary["alerts"]
    damage = [a for a in alerts if a["kind"] == m.FTC_FAULT_KIND_DAMAGE and a["state"] == m.FTC_ALERT_STATE_RAISED]
    assert len(damage) == 1 and len(alerts) == 1
    assert all(a["time_s"] > SC.damage[0].at_s for a in alerts)
    assert damage[0]["time_s"] <= SC.damage[0].at_s + 5.0
    assert damage[0]["severity"] == m.MAV_SEVERITY_CRITICAL


@pytest.mark.slow
def test_the_alert_history_keeps_the_earlier_flight_and_adds_this_one(first_run):
    out, _, summary, _ = first_run
    history = AlertHistory(out / "history.sqlite")
    earlier, condition = history.conditions()
    assert (earlier["text"], earlier["acknowledged_by"], earlier["state"]) == \
           (EARLIER_ALERT.text, "earlier operator", "active")
    [received] = summary["alerts"]
    assert (condition["vehicle_id"], condition["first_seen_s"], condition["text"], condition["state"]) == \
           (SC.vehicle_id, received["time_s"], received["text"], "active")
    assert condition["acknowledged_wall"] is None
    history.close()


@pytest.mark.slow
def test_tracking_error_small_before_and_after_damage(first_run):
    _, _, _, tm = first_run
    for chan, amp in zip(("theta", "psi"), AMPLITUDE_DEG):
        t, e = tm[f"tracking/e_{chan}_deg/t"], tm[f"tracking/e_{chan}_deg/v"]
        before = (t >= 10.0) & (t < SC.damage[0].at_s)
        after = t >= TRANSIENT_S[1]
        assert np.sqrt(np.mean(e[before] ** 2)) < 0.01 * amp
        assert np.sqrt(np.mean(e[after] ** 2)) < 0.01 * amp
        assert np.abs(e[(t >= TRANSIENT_S[0]) & (t < TRANSIENT_S[1])]).max() < 0.05 * amp


@pytest.mark.slow
def test_rerun_recording_has_the_expected_entities(first_run):
    import rerun.chunk as chunk
    out, _, _, _ = first_run
    store = chunk.RrdReader(str(out / "flight.rrd")).store()
    schema = str(store.schema())
    for entity in ("outputs/theta_deg", "outputs/theta_ref_deg", "outputs/psi_deg", "outputs/psi_ref_deg",
                   "attitude/phi_deg", "surfaces/elevator_deg", "surfaces/rudder_deg",
                   "detector/healthy_residual_norm", "detector/damaged_residual_norm", "alerts"):
        assert f"Entity path: /vehicle/1/{entity}\n" in schema, entity
    rows = sum(int(line.split("rows=")[1].split()[0]) for line in str(store.summary()).splitlines()
               if line.startswith("/vehicle/1/outputs/theta_deg "))
    assert rows == SC.samples + 1
    assert "TextLog:text" in schema
    assert "Entity path: /vehicle/1/pose/aircraft\n" in schema and "Entity path: /vehicle/1/path\n" in schema
    poses = sum(int(line.split("rows=")[1].split()[0]) for line in str(store.summary()).splitlines()
                if line.startswith("/vehicle/1/pose/aircraft "))
    assert poses == SC.samples + 1                       # one attitude per state sample
    assert "wall_time" in schema


@pytest.mark.slow
def test_the_recording_carries_the_dashboard_blueprint(first_run):
    import rerun.chunk as chunk
    out, _, _, _ = first_run
    reader = chunk.RrdReader(str(out / "flight.rrd"))
    [blueprint] = reader.blueprints()
    schema = str(reader.store(store=blueprint).schema())
    views = {line.split("Entity path: ")[1] for line in schema.splitlines()
             if line.strip().startswith("Entity path: /view/") and not line.endswith("/ViewContents")}
    assert len(views) == len(vehicle_view(SC.vehicle_id).contents[0].contents) + \
        len(vehicle_view(SC.vehicle_id).contents[1].contents)            # 3D, log and the time series


def hostile_publisher(stack, stop: threading.Event, sent: list):
    """Open a session to the stack's hub and spray malformed frames on the vehicle's keys."""
    s = session.open_session(session.embedded(is_hub=False, hub=stack.hub))
    good = Codec(1, messages.COMP_PLANT)
    wrong_sys = Codec(77, messages.COMP_PLANT)
    state = messages.PlantState.from_vector(10**9, np.zeros(9))
    corpus = [b"\x00garbage", b"\xfd\x09", messages.encode_state(wrong_sys, state),
              messages.encode_state(good, state)[:-5],
              good.encode(good.messages.MAVLink_hil_actuator_controls_message(0, [float("nan")] * 16, 0, 0))]
    try:
        while not stop.is_set():
            for key in (keys.state(1), keys.actuators(1), keys.command(1, "plant"), keys.run_status(1)):
                for payload in corpus:
                    s.put(key, payload)
                    sent.append(key)
            time.sleep(0.05)
    finally:
        s.close()


@pytest.mark.slow
def test_identical_numbers_on_a_second_run_despite_malformed_frames(first_run, tmp_path):
    _, _, summary1, tm1 = first_run
    stop, sent = threading.Event(), []

    def during(stack):
        threading.Thread(target=hostile_publisher, args=(stack, stop, sent), daemon=True).start()

    try:
        codes, summary2, tm2 = run_stack(tmp_path, during=during)
    finally:
        stop.set()
    assert len(sent) > 100
    assert codes == {"plant": 0, "fcc": 0, "detector": 0, "ground": 0}
    assert summary2["alerts"] == summary1["alerts"]
    assert set(tm1) == set(tm2)
    for name in tm1:
        np.testing.assert_array_equal(tm1[name], tm2[name], err_msg=name)
    assert summary2["samples_missed"] == 0
    # the rejections were counted (and logged once per kind) by the services
    assert sum(summary2["rejections"].values()) > 0
    plant_log = (tmp_path / "plant.log").read_text()
    assert "rejected input" in plant_log and "Traceback" not in plant_log


@pytest.mark.slow
@pytest.mark.parametrize("victim", ["fcc", "detector"])
def test_a_frozen_participant_gives_a_time_out_alert_not_a_hang(tmp_path, victim):
    """SIGSTOP: the process is there (its liveliness token too, until its lease) but silent."""
    path = tmp_path / "long.toml"
    path.write_text(scenario_text(duration_s=600.0, lockstep__timeout_s=2.0))
    stack = Stack(str(path), tmp_path / "run")
    seen = threading.Event()
    watcher = None
    try:
        stack.start()
        watcher = session.open_session(session.embedded(is_hub=False, hub=stack.hub))
        sub = watcher.declare_subscriber(keys.state(1), lambda sample: seen.set())
        assert seen.wait(60), "no state sample within 60 s"
        os.kill(stack.procs[victim].pid, signal.SIGSTOP)
        t_stop = time.monotonic()
        assert stack.procs["plant"].wait(timeout=30) == 1          # aborted, not hung
        assert time.monotonic() - t_stop < 15
        stack.procs["ground"].wait(timeout=30)
        sub.undeclare()
    finally:
        os.kill(stack.procs[victim].pid, signal.SIGCONT)
        if watcher is not None:
            watcher.close()
        stack.stop()
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["run_state"] == "aborted"
    assert any("LOCKSTEP ABORT" in a["text"] and victim in a["text"] for a in summary["alerts"])


def restart_mid_flight(out_dir, service: str) -> dict:
    """Fly the demo; once t >= 5 s, SIGKILL `service` and start it again; the exit codes."""
    stack = Stack(str(scenario_mod.DEFAULT_SCENARIO), out_dir)
    seen = threading.Event()
    codec = Codec(messages.GROUND_STATION_SYSTEM_ID, messages.COMP_GROUND_STATION)
    watcher = session.open_session(session.embedded(is_hub=False, hub=stack.hub))
    try:
        stack.start()
        sub = watcher.declare_subscriber(keys.state(1), lambda s: messages.decode_state(
            codec.decode(s.payload.to_bytes())).time_usec >= 5_000_000 and seen.set())
        assert seen.wait(60), "no state sample at t >= 5 s within 60 s"
        stack.kill(service)
        stack.respawn(service)
        codes = stack.wait(timeout_s=RUN_TIMEOUT_S)
        sub.undeclare()
    finally:
        watcher.close()
        stack.stop()
    return codes


@pytest.mark.slow
def test_a_killed_detector_is_not_waited_for_and_a_restarted_one_rejoins(first_run, tmp_path):
    """Issue 8: the detector killed mid-flight (alerted) and started again rejoins from the sample it
    joins at (afresh: its estimators start over); the loop is not disturbed: every number of the FCC
    equals the undisturbed demo flight's."""
    _, _, summary1, tm1 = first_run
    assert restart_mid_flight(tmp_path / "run", "detector") == {"plant": 0, "fcc": 0, "detector": 0, "ground": 0}
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["samples_missed"] == 0 and summary["run_state"] == "finished"
    lost, back = summary["alerts"][:2]
    assert (lost["text"], back["text"]) == ("DETECTOR LOST: liveliness token gone",
                                            "DETECTOR BACK: liveliness token up")
    tm2 = dict(np.load(tmp_path / "run" / "telemetry.npz"))
    for name in tm1:
        if not name.startswith("detector/"):
            np.testing.assert_array_equal(tm2[name], tm1[name], err_msg=name)
    t_res = tm2["detector/healthy_statistic/t"]
    assert t_res.min() < lost["time_s"] and t_res.max() == SC.duration_s - SC.period_s   # before and after
    # nothing while down: one gap from the kill to the new detector's first sample. That sample may
    # come before the ground station sees the new liveliness token ("BACK"), never long after it
    gap_start, gap_end = t_res[t_res <= lost["time_s"] + 0.1].max(), t_res[t_res > lost["time_s"] + 0.1].min()
    assert gap_end - gap_start > 1.0 and gap_end <= back["time_s"] + 1.0
    assert "detector lost" in (tmp_path / "run" / "plant.log").read_text()


@pytest.mark.slow
def test_a_restarted_ground_station_rejoins_keeping_the_earlier_recording(first_run, tmp_path):
    """Issue 8: the ground station killed mid-flight is not waited for; a new one joins, records
    from the sample it joins at into flight.1.rrd (flight.rrd, the first one's, is kept) and adds to
    the same alert history; the loop is not disturbed (the FCC's numbers equal the demo flight's)."""
    _, _, _, tm1 = first_run
    assert restart_mid_flight(tmp_path / "run", "ground") == {"plant": 0, "fcc": 0, "detector": 0, "ground": 0}
    run = tmp_path / "run"
    assert (run / "flight.rrd").stat().st_size > 1000 and (run / "flight.1.rrd").stat().st_size > 1000
    summary = json.loads((run / "summary.json").read_text())
    assert summary["run_state"] == "finished" and summary["samples_missed"] == 0
    joined = summary["first_sample_s"]
    assert 5.0 <= joined < SC.duration_s
    assert summary["samples_received"] == round((SC.duration_s - joined) / SC.period_s) + 1
    assert any(a["kind"] == 1 for a in summary["alerts"]) or joined > 32.0     # the damage, if it joined before
    tm2 = dict(np.load(run / "telemetry.npz"))
    for name in ("tracking/e_theta_deg", "tracking/e_psi_deg", "surfaces/elevator_deg", "fcc/theta_norm"):
        t1 = tm1[f"{name}/t"]
        np.testing.assert_array_equal(tm2[f"{name}/v"], tm1[f"{name}/v"][t1 >= tm2[f"{name}/t"][0] - 1e-9],
                                      err_msg=name)
    assert "ground_station lost" in (run / "plant.log").read_text()


@pytest.mark.slow
def test_ftc_up_stops_every_service_on_sigint(tmp_path):
    """`ftc up` interrupted mid-run: every child ends, the recording made so far is kept."""
    import subprocess
    import sys
    path = tmp_path / "long.toml"
    path.write_text(scenario_text(duration_s=600.0))
    out = tmp_path / "run"
    launcher = subprocess.Popen([sys.executable, "-m", "ftc_stack.cli", "up", "--scenario", str(path),
                                 "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not (out / "flight.rrd").exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(3.0)                                   # let samples flow
        launcher.send_signal(signal.SIGINT)
        output = launcher.communicate(timeout=30)[0].decode()
    finally:
        if launcher.poll() is None:
            launcher.kill()
    assert "stopping all services" in output
    left = subprocess.run(["pgrep", "-f", str(out)], capture_output=True, text=True).stdout.split()
    assert left == []                                     # no orphan service processes
    summary = json.loads((out / "summary.json").read_text())
    assert summary["samples_received"] > 0 and summary["samples_missed"] == 0


@pytest.mark.slow
def test_the_plant_service_flies_the_nonlinear_gtm_through_wing_damage(tmp_path):
    """§7.4.2 case I on the nonlinear GTM (ideal actuators) over the bus: tracks, banks hard at the damage."""
    base = scenario_mod.DEFAULT_SCENARIO.with_name("case1_gtm_ideal.toml")
    path = tmp_path / "gtm.toml"
    path.write_text(scenario_mod.variant_text(base, duration_s=40.0))
    codes, summary, tm = run_stack(tmp_path / "run", path)
    assert codes == {"plant": 0, "fcc": 0, "detector": 0, "ground": 0}
    assert summary["samples_received"] == 2001 and summary["samples_missed"] == 0
    t, phi = tm["attitude/phi_deg/t"], tm["attitude/phi_deg/v"]
    before, after = phi[t < 30.0], phi[(t > 30.0) & (t < 33.0)]
    assert np.abs(before).max() < 10.0                        # rudder-only yaw manoeuvre banks a little
    assert after.min() < -20.0 and after.min() < before.min() - 10.0     # the wing tip goes: rolls left
    for chan, amp in (("theta", 4.0), ("psi", 8.0)):                 # reference amplitudes [deg]
        te, e = tm[f"tracking/e_{chan}_deg/t"], tm[f"tracking/e_{chan}_deg/v"]
        assert np.sqrt(np.mean(e[te >= 35.0] ** 2)) < 0.01 * amp


@pytest.mark.slow
def test_fault_injection_over_the_bus_is_acknowledged_and_takes_effect(tmp_path):
    """MAV_CMD_INJECT_FAILURE on ftc/<vid>/cmd/plant: COMMAND_ACK for each; a gyro bias shows in q."""
    import queue as queue_mod
    base = scenario_mod.DEFAULT_SCENARIO.with_name("case1_gtm_ideal.toml")
    path = tmp_path / "gtm.toml"
    path.write_text(scenario_mod.variant_text(base, duration_s=600.0))
    stack = Stack(str(path), tmp_path / "run")
    gs = Codec(messages.GROUND_STATION_SYSTEM_ID, messages.COMP_GROUND_STATION, accept_system_ids={1})
    m = gs.messages
    acks, q_seen = queue_mod.SimpleQueue(), []
    watcher = None
    try:
        stack.start()
        watcher = session.open_session(session.embedded(is_hub=False, hub=stack.hub))
        subs = [watcher.declare_subscriber(keys.command_ack(1, "plant"),
                                           lambda s: acks.put(gs.decode(s.payload.to_bytes())[0])),
                watcher.declare_subscriber(keys.state(1), lambda s: q_seen.append(
                    messages.decode_state(gs.decode(s.payload.to_bytes())).q_radps))]
        deadline = time.monotonic() + 60
        while not q_seen and time.monotonic() < deadline:
            time.sleep(0.1)
        requests = [(m.FAILURE_UNIT_SENSOR_GYRO, m.FAILURE_TYPE_WRONG, 2, 0.5, m.MAV_RESULT_ACCEPTED),
                    (m.FAILURE_UNIT_SYSTEM_SERVO, m.FAILURE_TYPE_STUCK, 1, 0.0, m.MAV_RESULT_ACCEPTED),
                    (m.FAILURE_UNIT_SYSTEM_BATTERY, m.FAILURE_TYPE_OFF, 1, 0.0, m.MAV_RESULT_UNSUPPORTED)]
        results = []
        for unit, ftype, instance, value, _ in requests:
            n_before = len(q_seen)
            watcher.put(keys.command(1, "plant"), messages.encode_command(
                gs, 1, messages.Command(m.MAV_CMD_INJECT_FAILURE, (unit, ftype, instance, value, 0, 0, 0))))
            ack = acks.get(timeout=10)
            results.append((ack.command, ack.result))
            if unit == m.FAILURE_UNIT_SENSOR_GYRO:
                while len(q_seen) < n_before + 5:
                    time.sleep(0.05)
        for sub in subs:
            sub.undeclare()
    finally:
        if watcher is not None:
            watcher.close()
        stack.stop()
    assert results == [(m.MAV_CMD_INJECT_FAILURE, r[-1]) for r in requests]
    assert max(q_seen) > 0.45                      # the published pitch rate carries the 0.5 rad/s bias


@pytest.mark.slow
def test_realistic_actuators_make_the_dissertation_configuration_depart_and_the_plant_says_so(tmp_path):
    """docs/theory.md, F1: y = [θ, ψ] with the GTM's 5 Hz servos and delays diverges at any gain.
    The stack keeps running and the plant raises one simulation-validity alert when α leaves the tables."""
    base = scenario_mod.DEFAULT_SCENARIO.with_name("case1_gtm_ideal.toml")
    text = scenario_mod.variant_text(base, duration_s=3.0).replace("ideal_actuators = true", "ideal_actuators = false")
    text = text.replace("integration_step_s = 0.01", "integration_step_s = 0.005").replace("at_s = 30.0", "at_s = 2.0")
    path = tmp_path / "realistic.toml"
    path.write_text(text)
    codes, summary, tm = run_stack(tmp_path / "run", path)
    assert codes == {"plant": 0, "fcc": 0, "detector": 0, "ground": 0}
    validity = [a for a in summary["alerts"] if a["text"].startswith("SIM VALIDITY")]
    assert len(validity) == 1 and validity[0]["time_s"] < 2.0
    assert np.abs(tm["outputs/theta_deg/v"]).max() > 30.0          # it departed
