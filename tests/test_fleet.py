"""Five vehicles flown at once in lockstep on one bus (15 service processes and one ground station,
through a Zenoh router): every vehicle's telemetry and alerts are in the one recording, each in
its own entity tree and alert rows, none mixed up."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from ftc_stack import scenario as scenario_mod
from ftc_stack.launcher import Fleet
from ground_station.alert_history import AlertHistory
from tests.conftest import scenario_text

pytestmark = pytest.mark.slow      # every test here flies for tens of seconds (scripts/test.sh prints the durations)


VEHICLES = (1, 2, 3, 4, 5)
DAMAGED = (1, 3, 5)                 # the even ones fly the same manoeuvre without the wing-tip loss
DURATION_S = 40.0


def fleet_scenarios(tmp_path) -> list[str]:
    paths = []
    for vid in VEHICLES:
        text = scenario_text(vehicle_id=vid, duration_s=DURATION_S, name=f"fleet-{vid}")
        if vid not in DAMAGED:
            text = re.sub(r"\[\[faults\]\]\n(.+\n)+?\n", "", text)
            assert "[[faults]]" not in text
        path = tmp_path / f"vehicle{vid}.toml"
        path.write_text(text)
        paths.append(str(path))
    return paths


@pytest.fixture(scope="module")
def fleet_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fleet")
    fleet = Fleet(fleet_scenarios(tmp), tmp / "run")
    try:
        fleet.start()
        codes = fleet.wait(timeout_s=420)
    finally:
        fleet.stop()
    return tmp / "run", codes


def test_every_service_of_every_vehicle_finished(fleet_run):
    _, codes = fleet_run
    assert len(codes) == 3 * len(VEHICLES) + 1 and all(c == 0 for c in codes.values()), codes


def test_each_vehicle_has_every_sample_and_only_its_own_alerts(fleet_run):
    out, _ = fleet_run
    samples = scenario_mod.load(out / "vehicle-1" / "scenario.toml").samples
    for vid in VEHICLES:
        summary = json.loads((out / f"vehicle-{vid}" / "summary.json").read_text())
        assert (summary["vehicle_id"], summary["run_state"], summary["samples_missed"]) == (vid, "finished", 0)
        assert summary["samples_received"] == samples + 1
        damage = [a for a in summary["alerts"] if a["text"].startswith("DAMAGE")]
        assert len(damage) == (1 if vid in DAMAGED else 0), (vid, summary["alerts"])
    history = AlertHistory(out / "alerts.sqlite")
    assert sorted({c["vehicle_id"] for c in history.conditions()}) == list(DAMAGED)
    history.close()


def test_the_recording_holds_every_vehicle_in_its_own_tree_none_mixed_up(fleet_run):
    import rerun.chunk as chunk
    out, _ = fleet_run
    samples = scenario_mod.load(out / "vehicle-1" / "scenario.toml").samples
    store = chunk.RrdReader(str(out / "flight.rrd")).store()
    summary = str(store.summary())
    for vid in VEHICLES:
        rows = sum(int(line.split("rows=")[1].split()[0]) for line in summary.splitlines()
                   if line.startswith(f"/vehicle/{vid}/outputs/theta_deg "))
        assert rows == samples + 1, vid
        assert (f"/vehicle/{vid}/alerts " in summary) == (vid in DAMAGED), vid
    # the same scenario flown by 1 and 3 gives the same numbers; 2 (no damage) departs after 30 s:
    # its rudder does not have to make up for a lost wing tip
    tel = {vid: np.load(out / f"vehicle-{vid}" / "telemetry.npz") for vid in (1, 2, 3)}
    rudder = {vid: tel[vid]["surfaces/rudder_deg/v"] for vid in tel}
    np.testing.assert_array_equal(rudder[1], rudder[3])
    t = tel[1]["surfaces/rudder_deg/t"]
    np.testing.assert_array_equal(rudder[1][t < 30.0], rudder[2][t < 30.0])
    assert np.abs(rudder[1][t > 31.0] - rudder[2][t > 31.0]).max() > 0.5


def test_the_fleet_blueprint_has_a_tab_per_vehicle(fleet_run):
    import rerun.chunk as chunk
    out, _ = fleet_run
    reader = chunk.RrdReader(str(out / "flight.rrd"))
    [bp] = reader.blueprints()
    schema = str(reader.store(store=bp).schema())
    views = {line.split("Entity path: ")[1] for line in schema.splitlines()
             if line.strip().startswith("Entity path: /view/") and not line.endswith("/ViewContents")}
    assert len(views) == 11 * len(VEHICLES)
