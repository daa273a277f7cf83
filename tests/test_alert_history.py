"""The ground station's alert history (SQLite) and the terminal alert monitor (pure, no bus)."""

from __future__ import annotations

import csv
import json

import pytest

from ftc_bus import dialect
from ftc_bus.messages import Alert
from ftc_stack.cli import main as ftc
from ground_station.alert_history import AlertHistory
from ground_station.alert_monitor import table

M = dialect.load()


def alert(t_s: float, state=M.FTC_ALERT_STATE_RAISED, kind=M.FTC_FAULT_KIND_DAMAGE, source="detector.damage",
          component=0, pattern=0, text="DAMAGE", statistic=30.0, severity=M.MAV_SEVERITY_CRITICAL) -> Alert:
    return Alert(time_usec=int(t_s * 1e6), onset_usec=int((t_s - 2) * 1e6), alert_id=1, severity=severity,
                 kind=kind, state=state, source=source, text=text, component=component, statistic=statistic,
                 pattern=pattern)


def test_a_condition_lives_from_raised_to_cleared_and_a_new_raise_is_a_new_condition():
    h = AlertHistory()
    first = h.record(7, alert(62.0), wall=1000.0)
    assert h.record(7, alert(64.0, text="DAMAGE again"), wall=1002.0) == first      # seen again
    assert h.record(7, alert(80.0, state=M.FTC_ALERT_STATE_CLEARED, text="HEALTHY"), wall=1018.0) == first
    [c] = h.conditions()
    assert (c["first_seen_s"], c["last_seen_s"], c["state"], c["text"]) == (62.0, 80.0, "cleared", "DAMAGE again")
    assert c["onset_s"] == 60.0 and len(h.events(first)) == 3
    again = h.record(7, alert(90.0), wall=1030.0)
    assert again != first and h.conditions(active_only=True)[0]["id"] == again


def test_conditions_are_per_vehicle_source_and_component_and_another_kind_supersedes():
    h = AlertHistory()
    rudder = h.record(1, alert(70.0, source="detector.effect", component=3))
    elevator = h.record(1, alert(71.0, source="detector.effect", component=1))
    other_vehicle = h.record(2, alert(70.0, source="detector.effect", component=3))
    assert len({rudder, elevator, other_vehicle}) == 3
    disturbance = h.record(1, alert(75.0, kind=M.FTC_FAULT_KIND_DISTURBANCE))
    damage = h.record(1, alert(78.0))
    states = {c["id"]: c["state"] for c in h.conditions(vehicle_id=1)}
    assert states[disturbance] == "superseded" and states[damage] == "active"
    assert h.record(1, alert(79.0, state=M.FTC_ALERT_STATE_CLEARED, source="detector.kinematic")) is None
    assert len(h.events()) == 6                          # the unmatched clear is kept as an event


def test_acknowledgement_and_history_survive_a_restart(tmp_path):
    path = tmp_path / "alerts.sqlite"
    h = AlertHistory(path)
    cid = h.record(3, alert(61.0))
    assert h.acknowledge(cid, "pilot", wall=5.0)
    assert not h.acknowledge(cid, "someone else")       # the first acknowledgement is kept
    assert not h.acknowledge(cid + 100, "pilot")
    h.close()
    reopened = AlertHistory(path)
    [c] = reopened.conditions()
    assert (c["acknowledged_by"], c["acknowledged_wall"], c["state"]) == ("pilot", 5.0, "active")


def test_non_finite_numbers_are_stored_as_missing_not_refused():
    h = AlertHistory()
    cid = h.record(1, alert(61.0, statistic=float("nan")))
    assert h.events(cid)[0]["statistic"] is None


def test_export_csv_and_json_and_a_bad_format_is_named(tmp_path):
    h = AlertHistory()
    cid = h.record(4, alert(61.0, text='DAMAGE, "quoted"'))
    h.record(4, alert(70.0, state=M.FTC_ALERT_STATE_CLEARED))
    assert h.export(tmp_path / "h.csv") == 1
    [row] = list(csv.DictReader((tmp_path / "h.csv").open()))
    assert (row["id"], row["text"], row["state"]) == (str(cid), 'DAMAGE, "quoted"', "cleared")
    h.export(tmp_path / "h.json")
    [cond] = json.loads((tmp_path / "h.json").read_text())
    assert [e["state"] for e in cond["events"]] == [M.FTC_ALERT_STATE_RAISED, M.FTC_ALERT_STATE_CLEARED]
    with pytest.raises(ValueError, match=".csv or .json"):
        h.export(tmp_path / "h.xml")


def test_the_table_names_severity_fault_and_component():
    h = AlertHistory()
    h.record(5, alert(70.0, source="detector.effect", component=3, text="DAMAGE rudder effect 4%"))
    h.record(5, alert(71.0, kind=M.FTC_FAULT_KIND_ACTUATOR, source="detector.actuator", component=2,
                      pattern=M.FTC_FAULT_PATTERN_LOCK_IN_PLACE, text="ELLIB locked"))
    lines = table(h.conditions()).splitlines()
    assert lines[0].split()[:4] == ["id", "vehicle", "severity", "fault"]
    assert "CRITICAL  DAMAGE" in lines[2] and " rudder " in lines[2]
    assert "ACTUATOR/LOCK_IN_PLACE" in lines[3] and " ELLIB " in lines[3]


def test_the_alerts_command_acknowledges_exports_and_names_a_missing_history(tmp_path, capsys):
    db = tmp_path / "alerts.sqlite"
    assert ftc(["alerts", "--db", str(db)]) == 2
    h = AlertHistory(db)
    cid = h.record(1, alert(61.0))
    h.close()
    assert ftc(["alerts", "--db", str(db), "--ack", str(cid), "--by", "J. Doe"]) == 0
    assert ftc(["alerts", "--db", str(db), "--ack", str(cid)]) == 1
    assert ftc(["alerts", "--db", str(db)]) == 0
    assert "yes (J. Doe)" in capsys.readouterr().out
    assert ftc(["alerts", "--db", str(db), "--export", str(tmp_path / "out.json")]) == 0
    assert json.loads((tmp_path / "out.json").read_text())[0]["acknowledged_by"] == "J. Doe"
