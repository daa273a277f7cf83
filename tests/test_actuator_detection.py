"""Actuator-failure isolation over the bus: the services as processes on Zenoh, the plant reporting
each servo's position in ACTUATOR_OUTPUT_STATUS, the detector naming the surface and the pattern."""

import json
from pathlib import Path

from ftc_bus import messages
from ftc_bus.codec import Codec
from ftc_stack import scenario as scenario_mod
from ftc_stack.launcher import Stack

M = Codec(1, messages.COMP_DETECTOR).messages
LOCKS = (("ELLOB", 25.0), ("RUDU", 30.0))
HARD_OVER = ("ELRIB", 34.0)


def scenario_with_locks(path: Path, duration_s: float) -> Path:
    base = scenario_mod.DEFAULT_SCENARIO.with_name("detect_gtm.toml").read_text()
    start, end = base.index('[[faults]]\nkind = "damage"'), base.index("[sensors.noise_std]")
    locks = "".join(f'[[faults]]\nkind = "actuator"\nsurface = "{s}"\nmode = "lock"\nat_s = {t}\n\n' for s, t in LOCKS)
    locks += f'[[faults]]\nkind = "actuator"\nsurface = "{HARD_OVER[0]}"\nmode = "hard_over"\nvalue = 1.0\nat_s = {HARD_OVER[1]}\n\n'
    text = (base[:start] + locks + base[end:]).replace("duration_s = 180.0", f"duration_s = {duration_s}")
    path.write_text(text)
    return path


def test_locked_elevator_segment_and_rudder_are_named_with_their_onsets(tmp_path):
    """Then a hard-over of another elevator segment: named too, as a hard-over."""
    path = scenario_with_locks(tmp_path / "locks.toml", 45.0)
    stack = Stack(str(path), tmp_path / "run")
    try:
        stack.start()
        codes = stack.wait(timeout_s=300)
    finally:
        stack.stop()
    assert codes == {"plant": 0, "fcc": 0, "detector": 0, "ground": 0}
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["samples_missed"] == 0
    alerts = [a for a in summary["alerts"] if a["source"].startswith("detector")]
    assert all(a["time_s"] >= LOCKS[0][1] for a in alerts)                       # nothing before the first lock
    actuator = [a for a in alerts if a["kind"] == M.FTC_FAULT_KIND_ACTUATOR]
    named = {messages.MONITORED_SERVOS[a["component"] - 1]: a for a in actuator}
    assert set(named) == {s for s, _t in LOCKS} | {HARD_OVER[0]} and len(actuator) == len(LOCKS) + 1
    a = named[HARD_OVER[0]]
    assert a["pattern"] == M.FTC_FAULT_PATTERN_HARD_OVER and abs(a["onset_s"] - HARD_OVER[1]) <= 0.1
    damage = [a for a in alerts if a["kind"] == M.FTC_FAULT_KIND_DAMAGE and a["state"] == M.FTC_ALERT_STATE_RAISED]
    assert all(d["severity"] == M.MAV_SEVERITY_WARNING and "COUPLING" in d["text"] for d in damage)   # never "DAMAGE"
    for servo, at_s in LOCKS:
        a = named[servo]
        assert a["state"] == M.FTC_ALERT_STATE_RAISED and a["severity"] == M.MAV_SEVERITY_CRITICAL
        assert a["pattern"] == M.FTC_FAULT_PATTERN_LOCK_IN_PLACE and a["confidence"] > 0.9
        assert abs(a["onset_s"] - at_s) <= 0.1 and at_s < a["time_s"] <= at_s + 10.0
        assert servo in a["text"] and "locked" in a["text"]                        # the STATUSTEXT for humans
