"""Fault isolation over the bus: the services as processes on Zenoh. Actuators: the plant reports
each servo's position in ACTUATOR_OUTPUT_STATUS, the detector names the surface and the pattern.
Sensors: the chapter-12 bank and the output-sensor check on the §12.3 sensor pattern (linear GTM),
alerts naming the channel. Damage: the damage front names the GTM case and its surface."""

import json
from pathlib import Path

import pytest

from ftc_bus import messages
from ftc_bus.codec import Codec
from ftc_stack import offline
from ftc_stack import scenario as scenario_mod
from ftc_stack.launcher import Stack

pytestmark = pytest.mark.slow      # every test here flies for tens of seconds (scripts/test.sh prints the durations)

M = Codec(1, messages.COMP_DETECTOR).messages
LOCKS = (("ELLOB", 25.0), ("RUDU", 30.0))
HARD_OVER = ("ELRIB", 34.0)


def fly(path: Path, out: Path) -> dict:
    stack = Stack(str(path), out)
    try:
        stack.start()
        codes = stack.wait(timeout_s=300)
    finally:
        stack.stop()
    assert codes == {"plant": 0, "fcc": 0, "detector": 0, "ground": 0}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["samples_missed"] == 0
    return summary


def scenario_with_locks(path: Path, duration_s: float) -> Path:
    base = scenario_mod.DEFAULT_SCENARIO.with_name("detect_gtm.toml").read_text()
    start, end = base.index('[[faults]]\nkind = "damage"'), base.index("[sensors.noise_std]")
    locks = "".join(f'[[faults]]\nkind = "actuator"\nsurface = "{s}"\nmode = "lock"\nat_s = {t}\n\n' for s, t in LOCKS)
    locks += (f'[[faults]]\nkind = "actuator"\nsurface = "{HARD_OVER[0]}"\nmode = "hard_over"\nvalue = 1.0\n'
              f'at_s = {HARD_OVER[1]}\n\n')
    text = (base[:start] + locks + base[end:]).replace("duration_s = 180.0", f"duration_s = {duration_s}")
    path.write_text(text)
    return path


def test_the_damage_front_names_the_wing_tip_loss_within_two_seconds(tmp_path):
    """detect_gtm.toml (the shipped FCC, turbulence, noise) with the 25 % wing tip lost at 25 s: the
    front's alarm (DAMAGE, UNISOLATED) is the first detector alert, then within 2 s of the onset its
    declaration: case 4, the aileron the surface it affects most, the onset estimated."""
    onset_s = 25.0
    base = scenario_mod.DEFAULT_SCENARIO.with_name("detect_gtm.toml").read_text()
    text = base.replace("duration_s = 180.0", "duration_s = 30.0").replace("at_s = 60.0", f"at_s = {onset_s}")
    (tmp_path / "wing.toml").write_text(text)
    summary = fly(tmp_path / "wing.toml", tmp_path / "run")
    alerts = [a for a in summary["alerts"] if a["source"].startswith("detector")]
    assert alerts and all(a["time_s"] >= onset_s for a in alerts)
    front = [a for a in alerts if a["source"] == "detector.front"]
    assert alerts[0] is front[0] and front[0]["pattern"] == M.FTC_FAULT_PATTERN_UNISOLATED
    declared = front[1]
    assert declared["kind"] == M.FTC_FAULT_KIND_DAMAGE and declared["state"] == M.FTC_ALERT_STATE_RAISED
    assert declared["pattern"] == M.FTC_FAULT_PATTERN_CASE_4 and declared["time_s"] <= onset_s + 2.0
    assert messages.component_name("DAMAGE", declared["component"]) == "aileron"
    assert abs(declared["onset_s"] - onset_s) <= 0.5 and "Wingtip" in declared["text"]
    assert len(front) == 2                                          # declared once, latched


def test_locked_elevator_segment_and_rudder_are_named_with_their_onsets(tmp_path):
    """Then a hard-over of another elevator segment: named too, as a hard-over."""
    summary = fly(scenario_with_locks(tmp_path / "locks.toml", 45.0), tmp_path / "run")
    alerts = [a for a in summary["alerts"] if a["source"].startswith("detector")]
    assert all(a["time_s"] >= LOCKS[0][1] for a in alerts)                       # nothing before the first lock
    actuator = [a for a in alerts if a["kind"] == M.FTC_FAULT_KIND_ACTUATOR]
    named = {messages.MONITORED_SERVOS[a["component"] - 1]: a for a in actuator}
    assert set(named) == {s for s, _t in LOCKS} | {HARD_OVER[0]} and len(actuator) == len(LOCKS) + 1
    a = named[HARD_OVER[0]]
    assert a["pattern"] == M.FTC_FAULT_PATTERN_HARD_OVER and abs(a["onset_s"] - HARD_OVER[1]) <= 0.1
    damage = [a for a in alerts if a["kind"] == M.FTC_FAULT_KIND_DAMAGE and a["state"] == M.FTC_ALERT_STATE_RAISED]
    # never "DAMAGE": the front's unisolated alarm at an abrupt change is a warning, its declaration COUPLING
    unisolated = [d for d in damage if d["pattern"] == M.FTC_FAULT_PATTERN_UNISOLATED]
    assert all(d["severity"] == M.MAV_SEVERITY_WARNING and "ABRUPT CHANGE" in d["text"] for d in unisolated)
    assert all(d["severity"] == M.MAV_SEVERITY_WARNING and "COUPLING" in d["text"]
               for d in damage if d not in unisolated)
    for servo, at_s in LOCKS:
        a = named[servo]
        assert a["state"] == M.FTC_ALERT_STATE_RAISED and a["severity"] == M.MAV_SEVERITY_CRITICAL
        assert a["pattern"] == M.FTC_FAULT_PATTERN_LOCK_IN_PLACE and a["confidence"] > 0.9
        assert abs(a["onset_s"] - at_s) <= 0.1 and at_s < a["time_s"] <= at_s + 10.0
        assert servo in a["text"] and "locked" in a["text"]                        # the STATUSTEXT for humans


def test_the_sensor_bank_names_only_biased_sensors_of_the_12_3_pattern(tmp_path):
    """zx2 = 1.1 w_b + 2 sin t, zx4 = 0.9 θ + 1° sin 2t from 30 s: every sensor alert is raised after
    the onset, is a SENSOR_BIAS and names w_b or θ; w_b, whose bias the dynamics show most, is named.
    The output-sensor check of §12.2.2.2 on θ (the FCC's output) declares θ's bias, once, and keeps it."""
    summary = fly(scenario_mod.DEFAULT_SCENARIO.with_name("sensor_12_3_linear.toml"), tmp_path / "run")
    sensor = [a for a in summary["alerts"] if a["kind"] == M.FTC_FAULT_KIND_SENSOR]
    raised = [a for a in sensor if a["state"] == M.FTC_ALERT_STATE_RAISED]
    assert all(a["time_s"] > 30.0 and a["pattern"] == M.FTC_FAULT_PATTERN_SENSOR_BIAS and 0 < a["confidence"] <= 1
               and a["severity"] == M.MAV_SEVERITY_CRITICAL for a in raised)
    channels = messages.PlantState.channels()
    bank = [a for a in raised if a["source"] == "detector.sensor"]
    named = {channels[a["component"] - 1] for a in bank}
    assert "w_b_ftps" in named and named <= {"w_b_ftps", "theta_rad"}
    assert all(abs(a["onset_s"] - 30.0) <= 1.0 for a in bank)
    output = [a for a in sensor if a["source"] == "detector.output"]
    assert [(channels[a["component"] - 1], a["state"]) for a in output] == [("theta_rad", M.FTC_ALERT_STATE_RAISED)]
    assert 30.0 <= output[0]["onset_s"] < output[0]["time_s"] and "SENSOR output theta_rad bias" in output[0]["text"]
    # the offline loop runs the same detector system: the same decisions, to the sample
    run = offline.run(scenario_mod.load(scenario_mod.DEFAULT_SCENARIO.with_name("sensor_12_3_linear.toml")))
    assert [(round(t, 6), biased) for t, biased, _onset in run.output_decisions] == [
        (round(output[0]["time_s"], 6), True)]
