"""Scenario and bus config files: a bad file gets an error that names the field."""

import json
import tomllib

from pathlib import Path

import numpy as np
import pytest

from ftc_bus import session
from ftc_stack import scenario as scenario_mod
from tests.conftest import scenario_text


def test_shipped_scenario_is_dissertation_case_one():
    sc = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO)
    assert sc.period_s == 0.02 and sc.damage[0].at_s == 30.0 and sc.damage[0].case == 1
    r = sc.reference.at(12.34)
    import math
    excitation = [sum(a * math.sin(w * 12.34 + p) for a, w, p in chan[1:]) for chan in sc.reference.sinusoids]
    assert r[0] - excitation[0] == pytest.approx(4 * math.pi / 180 * math.sin(0.1 * 12.34))
    assert r[1] - excitation[1] == pytest.approx(-8 * math.pi / 180 * math.sin(0.15 * 12.34))


@pytest.mark.parametrize("overrides, field", [
    ({"period_s": -0.02}, "scenario.period_s"),
    ({"period_s": 0.0000005}, "scenario.period_s"),
    ({"vehicle_id": 300}, "scenario.vehicle_id"),
    ({"model": "boeing"}, "scenario.model"),
    ({"clock": "sometimes"}, "scenario.clock"),
    ({"duration_s": "long"}, "scenario.duration_s"),
    ({"fcc__gamma_fraction": "high"}, "fcc"),
])
def test_bad_fields_are_named(overrides, field):
    with pytest.raises(scenario_mod.ScenarioError, match=field.replace(".", r"\.")):
        scenario_mod.parse(scenario_text(**overrides))


def test_unknown_tables_and_fields_are_named():
    with pytest.raises(scenario_mod.ScenarioError, match=r"surprise: unknown field; known: \['detector'"):
        scenario_mod.parse(scenario_text() + "\n[surprise]\nx = 1\n")
    with pytest.raises(scenario_mod.ScenarioError, match=r"<string>:\d+: fcc\.warp: unknown field; known: \['Gamma'"):
        scenario_mod.parse(scenario_text().replace("[fcc]", "[fcc]\nwarp = 9"))
    with pytest.raises(scenario_mod.ScenarioError, match=r"faults\[0\].at_s"):
        scenario_mod.parse(scenario_text().replace("at_s = 30.0", "at_s = 900.0"))
    with pytest.raises(scenario_mod.ScenarioError, match="line"):
        scenario_mod.parse("[scenario\nname=")


@pytest.mark.parametrize("line, field", [("heading_to_bank_kp = -1.0", "fcc.heading_to_bank_kp"),
                                         ("heading_to_bank_ki_per_s = \"fast\"", "fcc.heading_to_bank_ki_per_s"),
                                         ("adaptation_weights = 0.1", "fcc.adaptation_weights"),
                                         ("adaptation_weights = {w_b_ftps = \"low\"}", "fcc.adaptation_weights")])
def test_bad_loop_fields_are_named(line, field):
    text = scenario_text().replace("[fcc]\n", f"[fcc]\n{line}\n", 1)
    assert line in text
    with pytest.raises(scenario_mod.ScenarioError, match=field.replace(".", r"\.")):
        scenario_mod.parse(text)


def test_bus_config_file(tmp_path):
    good = tmp_path / "bus.json"
    good.write_text(json.dumps({"mode": "client", "connect": ["tcp/10.0.0.1:7447"]}))
    cfg = session.load(good)
    assert cfg.mode == "client" and cfg.connect == ["tcp/10.0.0.1:7447"]
    for bad, message in [({"mode": "boss"}, "mode"), ({"connect": ["nowhere"]}, "endpoint"),
                         ({"colour": 1}, "unknown keys")]:
        good.write_text(json.dumps(bad))
        with pytest.raises(session.BusConfigError, match=message):
            session.load(good)
    good.write_text("{not json")
    with pytest.raises(session.BusConfigError, match="cannot read"):
        session.load(good)


def test_detector_inputs_are_a_list_of_names():
    text = scenario_text()
    sc = scenario_mod.parse(text.replace("[detector.damage]",
                                         '[detector]\ninputs = ["elevator_deg", "rudder_deg"]\n[detector.damage]'))
    assert sc.detector.inputs == ("elevator_deg", "rudder_deg")
    with pytest.raises(scenario_mod.ScenarioError, match=r"detector\.inputs\[0\]: must be a valid string, got 1"):
        scenario_mod.parse(text.replace("[detector.damage]", "[detector]\ninputs = [1, 2]\n[detector.damage]"))


def test_a_plant_dead_zone_is_checked_where_it_is_written():
    text = scenario_text(model="gtm")
    for option in ("dead_zone_deg", "backlash_deg"):
        table = f"\n[plant]\nparameter_set = \"2009\"\n{option} = {{dz}}\n"
        sc = scenario_mod.parse(text + table.format(dz="{ ELLOB = 0.5, RUDU = [-0.25, 0.5] }"))
        assert sc.plant[option] == {"ELLOB": 0.5, "RUDU": [-0.25, 0.5]}
        for bad in ("{ ELLOB = -0.5 }", "{ RUDU = [0.25, 0.5] }", '{ ELLOB = "wide" }', "{ ELLOB = [1, 2, 3] }"):
            with pytest.raises(scenario_mod.ScenarioError, match=rf"plant\.{option}\.(ELLOB|RUDU)"):
                scenario_mod.parse(text + table.format(dz=bad))
    jets = "\n[plant]\nparameter_set = \"2009\"\nsja = {sja}\n"
    assert scenario_mod.parse(text + jets.format(sja="{ RUDU = [3.0, 4.0] }")).plant["sja"] == {"RUDU": [3.0, 4.0]}
    for bad in ("{ RUDU = [0.0, 4.0] }", "{ RUDU = 3.0 }", "{ RUDU = [1.0, true] }"):
        with pytest.raises(scenario_mod.ScenarioError, match=r"plant\.sja\.RUDU"):
            scenario_mod.parse(text + jets.format(sja=bad))


def test_a_detector_calibration_is_taken_by_name_and_the_table_s_own_fields_win(tmp_path, monkeypatch):
    text = scenario_text()
    plain = scenario_mod.parse(text).detector
    taken = scenario_mod.parse(with_calibration(text, "gtm_100kt")).detector
    written = tomllib.loads((scenario_mod.CALIBRATIONS / "gtm_100kt.toml").read_text())
    assert taken.damage.coupling_drift == written["damage"]["coupling_drift"] != plain.damage.coupling_drift
    assert taken.effectiveness.baseline == tuple(written["effectiveness"]["baseline"])
    assert len(taken.front.thresholds) == len(taken.front.sigma) == 6
    assert taken.inputs == ("elevator_deg", "aileron_deg", "rudder_deg", "throttle_frac") != plain.inputs
    assert taken.damage.healthy_threshold == plain.damage.healthy_threshold == 0.0046   # the table's own wins
    with pytest.raises(scenario_mod.ScenarioError,
                       match=r"detector\.calibration: unknown calibration 'gtm_1kt'.*gtm_90kt"):
        scenario_mod.parse(with_calibration(text, "gtm_1kt"))
    monkeypatch.setattr(scenario_mod, "CALIBRATIONS", tmp_path)     # a calibration may hold only measured values
    (tmp_path / "loose.toml").write_text("[damage]\nhealthy_threshold = 3.0\nwindow_s = 5.0\n")
    (tmp_path / "broken.toml").write_text("healthy_threshold = \n")
    with pytest.raises(scenario_mod.ScenarioError, match=r"loose\.toml sets damage = .*'window_s'"):
        scenario_mod.parse(with_calibration(text, "loose"))
    with pytest.raises(scenario_mod.ScenarioError, match=r"cannot read .*broken\.toml"):
        scenario_mod.parse(with_calibration(text, "broken"))


def test_the_gtm_schedule_interpolates_every_number_in_airspeed_and_refuses_speeds_outside_it():
    text = (Path(scenario_mod.__file__).parent / "scenarios/detect_gtm.toml").read_text()
    text = text.replace('calibration = "gtm_90kt"', 'calibration = "gtm"')
    assert 'calibration = "gtm"' in text and "eas_kts = 90.0" in text

    def at(eas: float, extra: str = ""):
        return scenario_mod.parse(text.replace("eas_kts = 90.0", f"eas_kts = {eas}") + extra).detector

    points = [scenario_mod.parse(text.replace('calibration = "gtm"', f'calibration = "{name}"')).detector
              for name in ("gtm_90kt", "gtm_100kt")]
    for point, eas in zip(points, (90.0, 100.0)):      # at a point: that file's numbers exactly
        d = at(eas)
        assert d.state_scale == point.state_scale and d.front.thresholds == point.front.thresholds
        assert d.damage.healthy_threshold == point.damage.healthy_threshold
    middle = at(95.0)
    assert middle.damage.healthy_threshold == pytest.approx(
        (points[0].damage.healthy_threshold + points[1].damage.healthy_threshold) / 2)
    assert middle.front.thresholds == pytest.approx(
        [(a + b) / 2 for a, b in zip(points[0].front.thresholds, points[1].front.thresholds)])
    assert at(97.5).kinematic.thresholds == pytest.approx(
        [0.25 * a + 0.75 * b for a, b in zip(points[0].kinematic.thresholds, points[1].kinematic.thresholds)])
    # the front carries every point, for a scheduled change to move to
    assert [p.eas_kts for p in middle.front.schedule] == [90.0, 100.0]
    assert middle.front.at_speed(100.0).thresholds == points[1].front.thresholds
    halfway = np.mean([points[0].front.whitening, points[1].front.whitening], axis=0)
    assert middle.front.whitening == pytest.approx(halfway)
    assert middle.front.at_speed(90.0).whitening == points[0].front.whitening
    with pytest.raises(scenario_mod.ScenarioError, match=r"detector\.calibration: .*110 kt is outside .*90.0, 100.0"):
        at(110.0)
    change = "\n[[operating_points]]\nat_s = 30.0\neas_kts = 120.0\nramp_s = 10.0\n"
    with pytest.raises(scenario_mod.ScenarioError, match=r"operating_points\[0\].*120 kt is outside"):
        at(95.0, change)
    with pytest.raises(scenario_mod.ScenarioError, match=r"needs \[plant\] eas_kts"):
        scenario_mod.parse(text.replace("eas_kts = 90.0", ""))


def with_calibration(text: str, name: str) -> str:
    return text.replace("[detector.damage]", f'[detector]\ncalibration = "{name}"\n[detector.damage]', 1)


def test_every_shipped_calibration_is_whole():
    """Each file sets every measured field, with one input scale per input and one kinematic
    threshold per pattern, so that no scenario flies half-calibrated."""
    from detector_service import kinematic_bank
    for path in sorted(scenario_mod.CALIBRATIONS.glob("*.toml")):
        values = tomllib.loads(path.read_text())
        if "points" in values:          # a speed schedule: each point a whole calibration of this folder
            assert set(values) == {"points"} and len(values["points"]) >= 2, path
            assert all((path.parent / f"{p['calibration']}.toml").exists() for p in values["points"]), path
            continue
        assert set(values) == set(scenario_mod.CALIBRATED_FIELDS), path
        assert len(values["input_scale"]) == len(values["inputs"]) and len(values["state_scale"]) == 9, path
        assert set(values["damage"]) == set(scenario_mod.CALIBRATED_FIELDS["damage"]), path
        assert len(values["kinematic"]["thresholds"]) == len(kinematic_bank.PATTERNS), path


def test_ftc_up_refuses_a_setting_the_fcc_would_refuse_before_any_process_starts(tmp_path):
    """Scenario.preflight builds the FCC and the detector system: a weight outside (0, 1] is named
    with its field, exit 2, and no service (no run folder) is started."""
    import subprocess
    import sys

    text = scenario_mod.variant_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("[fcc]", "[fcc]\nadaptation_weights = { w_b_ftps = 1.5 }", 1))
    proc = subprocess.run([sys.executable, "-m", "ftc_stack.cli", "up", "--scenario", str(bad), "--out",
                           str(tmp_path / "run")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "fcc.adaptation_weights.w_b_ftps: must be less than or equal to 1" in proc.stderr
    assert not (tmp_path / "run").exists()
    with pytest.raises(scenario_mod.ScenarioError, match="detector: input_scale needs 2"):
        scenario_mod.parse(text.replace("[detector.damage]", "[detector]\ninput_scale = [1.0]\n[detector.damage]",
                                        1)).preflight()
