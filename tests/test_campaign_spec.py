"""Campaign files, the bus commands they become, metrics and expectations (pure logic, no bus)."""

import math
from pathlib import Path

import numpy as np
import pytest

from fcc_service.mrac import DiscreteMRAC, MracConfig
from ftc_bus import dialect
from ftc_stack import scenario as scenario_mod
from ftc_stack import toml_lines
from ftc_stack.campaign import injection, metrics, spec
from plant_service import fault_commands
from plant_service.faults import ActuatorFault, SensorFault, Wind
from plant_service.gtm.actuators import SERVO_SURFACES
from plant_service.trim import operating_point

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "campaigns" / "example.toml"
M = dialect.load()

SMALL = """
[campaign]
name = "t"
[defaults]
model = "linear"
period_s = 0.02
duration_s = 10.0
[defaults.detector.damage]
healthy_threshold = 0.0046
damaged_threshold = 0.05
[[scenarios]]
name = "a"
controllers = ["adaptive", "fixed"]
[[scenarios.faults]]
kind = "damage"
case = 1
at_s = 5.0
[scenarios.expect]
detected_within_s = 3
[[scenarios]]
name = "b"
[[scenarios.faults]]
kind = "sensor"
channel = "theta_rad"
bias = 0.01
at_s = 2.0
clear_s = 4.0
"""


def error_of(text: str) -> str:
    with pytest.raises(spec.CampaignError) as exc:
        spec.parse(text, "c.toml")
    return str(exc.value)


def test_shipped_campaigns_parse():
    for path in sorted((ROOT / "campaigns").glob("*.toml")):
        campaign = spec.load(path)
        assert campaign.scenarios, path
        assert len({cs.name for cs in campaign.scenarios}) == len(campaign.scenarios)


def test_scenarios_merge_defaults_and_expand_controllers():
    c = spec.parse(SMALL, "c.toml")
    assert [cs.name for cs in c.scenarios] == ["a [adaptive]", "a [fixed]", "b"]
    adaptive, fixed, b = c.scenarios
    assert adaptive.scenario.fcc.adapt and not fixed.scenario.fcc.adapt
    assert fixed.scenario.fcc.init_fraction == 1.0                  # the nominal matching gains
    assert adaptive.scenario.detector.damage.healthy_threshold == 0.0046    # from the defaults
    assert [e.name for e in adaptive.expectations] == ["detected_within_s"]
    assert b.scenario.faults[0].clear_s == 4.0


def test_a_scenarios_reference_replaces_the_default_one_whole_while_other_tables_merge():
    text = SMALL.replace("[defaults.detector.damage]", "[defaults.reference]\ntheta = [[0.1, 1.0, 0.0]]\n"
                         "[defaults.fcc]\ngamma_fraction = 0.3\n[defaults.detector.damage]")
    text = text.replace('name = "b"\n', 'name = "b"\n[scenarios.reference]\ntheta_steps = [[0.05, 1.0]]\n'
                                         '[scenarios.fcc]\ninit_fraction = 0.9\n')
    a, _, b = spec.parse(text, "c.toml").scenarios
    assert a.scenario.reference.sinusoids[0] == ((0.1, 1.0, 0.0),)
    assert b.scenario.reference.sinusoids[0] == () and b.scenario.reference.steps[0] == ((0.05, 1.0),)
    assert (b.scenario.fcc.gamma_fraction, b.scenario.fcc.init_fraction) == (0.3, 0.9)


@pytest.mark.parametrize("change, where", [
    (("at_s = 5.0", "at_s = 50.0"), "c.toml:17: scenarios[0].faults[0].at_s: must be within the run"),
    (("detected_within_s = 3", "detected_in = 3"), "c.toml:19: scenarios[0].expect.detected_in: unknown expectation"),
    (("detected_within_s = 3", "detected_within_s = \"soon\""),
     "c.toml:19: scenarios[0].expect.detected_within_s: expected float"),
    (("period_s = 0.02", "period_s = -1"), "c.toml:6: defaults.period_s: must be greater than 0, got -1"),
    (('controllers = ["adaptive", "fixed"]', 'controllers = ["pid"]'), "c.toml:13: scenarios[0].controllers:"),
    (('name = "b"', 'name = "a"'), "c.toml:21: scenarios[1].name: duplicate scenario name"),
    (('name = "b"', 'name = "b"\nvehicle_id = 3'),
     "c.toml:22: scenarios[1].vehicle_id: unknown field (the runner assigns it)"),
    (("bias = 0.01", "noise_std = -1.0"),
         "c.toml:25: scenarios[1].faults[0].noise_std: must be greater than or equal to 0, got -1.0"),
    (('channel = "theta_rad"', 'channel = "nose_cone"'),
     "c.toml:22: scenarios[1].faults: scheduled fault at t=2.0 s: no sensor channel"),
    (("case = 1", "case = 7"), "c.toml:14: scenarios[0].faults: scheduled fault at t=5.0 s: damage case 7"),
    (("damaged_threshold = 0.05", "damaged_threshold = nan"),
     "c.toml:10: defaults.detector.damage.damaged_threshold: must be a finite number, got nan"),
    (("[defaults.detector.damage]", '[defaults.detector]\ncalibration = "gtm_95kt"\n[defaults.detector.damage]'),
     "c.toml:9: defaults.detector.calibration: unknown calibration 'gtm_95kt'"),
    (("damaged_threshold = 0.05", "damaged_threshold = 0.05\nwindow_s = true"),
     "c.toml:11: defaults.detector.damage.window_s: must be a valid number, got True"),
    (("damaged_threshold = 0.05", "damaged_threshold = 0.05\nwindw_s = 3.0"),
     "c.toml:11: defaults.detector.damage.windw_s: unknown field; known: ['am', "),
    (("[[scenarios]]\nname = \"b\"", "[[scenarios]]\nname = \"b\"\n[scenarios.fcc]\ngamma = \"big\""),
     "c.toml:23: scenarios[1].fcc.gamma:"),
    (("[[scenarios]]\nname = \"b\"", "[[scenarios]]\nname = \"b\"\n[scenarios.fcc]\n"
      "adaptation_weights = { w_b_ftps = 1.5 }"),
     "c.toml:23: scenarios[1].fcc.adaptation_weights.w_b_ftps: must be less than or equal to 1, got 1.5"),
    # refused by the detector's own checks against the aircraft (Scenario.preflight)
    (("[defaults.detector.damage]", "[defaults.detector]\ninput_scale = [1.0]\n[defaults.detector.damage]"),
     "c.toml:8: defaults.detector: input_scale needs 2 positive values"),
])
def test_a_bad_campaign_is_rejected_naming_line_and_field(change, where):
    old, new = change
    assert old in SMALL
    assert where in error_of(SMALL.replace(old, new, 1))


def test_expectations_for_one_controller_only():
    text = SMALL.replace("detected_within_s = 3\n", "detected_within_s = 3\n[scenarios.expect.fixed]\n"
                                                     "detected_within_s = 8\nmax_bank_deg = 40\n")
    adaptive, fixed, _ = spec.parse(text, "c.toml").scenarios
    assert [(e.name, e.value) for e in adaptive.expectations] == [("detected_within_s", 3.0)]
    assert [(e.name, e.value) for e in fixed.expectations] == [("detected_within_s", 8.0), ("max_bank_deg", 40.0)]
    assert "c.toml:22: scenarios[0].expect.fixed.bank: unknown expectation" in error_of(
        text.replace("max_bank_deg = 40", "bank = 40"))


def test_an_operating_point_without_trim_is_refused_before_flying():
    text = EXAMPLE.read_text().replace("eas_kts = 90.0", "eas_kts = 20.0")
    assert "no wings-level trim at 20.0 kt" in error_of(text)


def test_toml_syntax_errors_name_the_line():
    assert "line 3" in error_of("[campaign]\nname = 'x'\nparallel = = 2\n")
    assert "needs at least one [[scenarios]]" in error_of("[campaign]\nname = 'x'\n")


def test_key_lines_follow_arrays_of_tables():
    lines = toml_lines.key_lines(SMALL)
    assert lines[("scenarios", 1, "faults", 0, "channel")] == 24
    assert lines[("scenarios", 0, "expect", "detected_within_s")] == 19
    assert lines[("defaults", "detector", "damage", "healthy_threshold")] == 9


def test_faults_become_the_commands_the_plant_translates_back():
    """command_for is the inverse of the plant's command handling, for every kind of fault."""
    channels = ("theta_rad", "q_radps", "p_radps", "r_radps", "airspeed_ftps", "altitude_ft", "psi_rad")
    cases = [("actuator", "ELROB", ActuatorFault("lock")), ("actuator", "RUDU", ActuatorFault("hard_over", -1.0)),
             ("actuator", "AILL", ActuatorFault("float")), ("actuator", "ELLIB", ActuatorFault("loss", 0.4)),
             ("actuator", "ELLOB", None), ("sensor", "q_radps", SensorFault(bias=0.5)),
             ("sensor", "airspeed_ftps", SensorFault(stuck=True)), ("sensor", "psi_rad", SensorFault(noise_std=0.01)),
             ("sensor", "r_radps", None), ("sensor", "theta_rad", SensorFault(gain=1.1, bias=0.02, drift_per_s=0.001)),
             ("sensor", "theta_rad", None), ("sensor", "p_radps", SensorFault(gain=0.5))]
    for kind, target, fault in cases:
        [(command, params)] = fault_commands.commands_for(M, kind, target, fault, SERVO_SURFACES, channels)
        p = [float(np.float32(v)) for v in params] + [0.0] * (7 - len(params))   # COMMAND_LONG carries float32
        if command == M.MAV_CMD_INJECT_FAILURE:
            back = fault_commands.translate(M, int(p[0]), int(p[1]), int(p[2]), p[3], SERVO_SURFACES)
        else:
            assert command == M.FTC_CMD_SET_SENSOR_FAULT
            back = fault_commands.sensor_command(p, channels)
        assert (back.kind, back.target) == (kind, target)
        if fault is None:
            assert back.fault is None
        else:
            for field in fault.__dataclass_fields__:
                want, got = getattr(fault, field), getattr(back.fault, field)
                expected = want if isinstance(want, (str, bool)) else pytest.approx(want, rel=1e-6)
                assert got == expected, (target, field)
    for case in (4, None):
        [(command, params)] = fault_commands.commands_for(M, "damage", "damage", case, (), ())
        assert command == M.FTC_CMD_SET_DAMAGE and fault_commands.damage_command(params).fault == (case or 0)
    with pytest.raises(fault_commands.Unsupported):
        fault_commands.damage_command((float("nan"),))
    wind = Wind(north_ftps=3.0, sigma_w_ftps=2.0)
    [(command, params)] = fault_commands.commands_for(M, "wind", "air", wind, SERVO_SURFACES, channels)
    assert fault_commands.wind_command(params).fault == wind
    assert fault_commands.wind_command(fault_commands.commands_for(M, "wind", "air", None, (), ())[0][1]).fault is None


def test_a_periodic_gust_is_a_second_command_that_adds_to_the_wind():
    """Chapter 9's known-frequency disturbance: FTC_CMD_SET_WIND, then FTC_CMD_SET_WIND_PERIODIC; the
    fault manager composes them into the scenario file's wind, and zero amplitudes remove the gust."""
    from plant_service.faults import FaultManager, Wind
    wind = Wind(east_ftps=-4.0, sigma_w_ftps=1.0, periodic_down_ftps=2.0, periodic_freq_radps=1.5)
    commands = fault_commands.commands_for(M, "wind", "air", wind, (), ())
    assert [c for c, _ in commands] == [M.FTC_CMD_SET_WIND, M.FTC_CMD_SET_WIND_PERIODIC]
    manager = FaultManager({}, supports_wind=True)
    manager.request(fault_commands.wind_command(commands[0][1]))
    manager.request(fault_commands.periodic_wind_command(commands[1][1]))
    manager.at_sample(20_000)
    assert manager.active.wind == wind
    manager.request(fault_commands.periodic_wind_command((0.0, 0.0, 0.0, 0.0)))
    manager.at_sample(40_000)
    assert manager.active.wind == Wind(east_ftps=-4.0, sigma_w_ftps=1.0)
    for bad in [(1.0, 0.0, 0.0, 0.0), (float("nan"), 0.0, 0.0, 1.0)]:      # no frequency; not finite
        with pytest.raises(fault_commands.Unsupported):
            fault_commands.periodic_wind_command(bad)
    assert FaultManager({}).request(fault_commands.periodic_wind_command((1.0, 0, 0, 1.0))) != 0   # no air data


def test_a_signal_bias_is_a_second_command_that_adds_to_the_channels_fault():
    """(2.1.17) z = k x + b + b_f sin(ω t): FTC_CMD_SET_SENSOR_FAULT, then FTC_CMD_SET_SENSOR_SIGNAL_BIAS;
    the fault manager composes them at the sample boundary into the scenario file's fault."""
    from plant_service.faults import FaultManager
    channels = ("w_b_ftps", "theta_rad")
    fault = SensorFault(gain=1.2, bias=0.1, signal_bias=0.5, signal_freq_radps=2.0)
    commands = fault_commands.commands_for(M, "sensor", "theta_rad", fault, (), channels)
    assert [c for c, _ in commands] == [M.FTC_CMD_SET_SENSOR_FAULT, M.FTC_CMD_SET_SENSOR_SIGNAL_BIAS]
    manager = FaultManager({}, sensor_channels=channels)
    manager.request(fault_commands.sensor_command(list(commands[0][1]) + [0.0], channels))
    manager.request(fault_commands.signal_bias_command(commands[1][1], channels))
    manager.at_sample(20_000)
    assert manager.active.sensors["theta_rad"] == (fault, 20_000)
    only_signal = fault_commands.commands_for(M, "sensor", "w_b_ftps",
                                              SensorFault(signal_bias=1.0, signal_freq_radps=1.0), (), channels)
    assert [c for c, _ in only_signal] == [M.FTC_CMD_SET_SENSOR_SIGNAL_BIAS]
    manager.request(fault_commands.signal_bias_command(only_signal[0][1], channels))
    manager.request(fault_commands.signal_bias_command((0.0, 0.0, 0.0), channels))     # b_f = 0: removed again
    manager.at_sample(40_000)
    assert "w_b_ftps" not in manager.active.sensors and manager.active.sensors["theta_rad"][0] == fault
    with pytest.raises(fault_commands.Unsupported):
        fault_commands.signal_bias_command((7.0, 1.0, 1.0), channels)


def test_injections_are_due_at_sample_boundaries_in_time_order():
    c = spec.parse(SMALL.replace("at_s = 2.0", "at_s = 2.011"), "c.toml")
    b = c.scenarios[2]
    items = injection.schedule(b.scenario, spec.check_model(b.scenario))
    assert [(i.sample, i.what.split(":")[0]) for i in items] == [(101, "sensor theta_rad"),
                                                                  (200, "clear sensor theta_rad")]
    assert items[0].command == M.FTC_CMD_SET_SENSOR_FAULT and items[0].time_s == pytest.approx(2.02)


def test_reference_steps_and_doublets():
    sc = scenario_mod.parse(scenario_mod.variant_text().replace(
        "[reference]", "[reference]\ntheta_steps = [[0.1, 2.0]]\npsi_doublets = [[0.05, 1.0, 0.5]]\n"
                       "psi_offset_rad = 0.01"))
    ref = dataclasses_free_reference(sc.reference)
    assert ref.at(1.99)[0] == pytest.approx(sc.reference.at(1.99)[0] - 0.0)
    assert sc.reference.at(2.0)[0] - sc.reference.at(1.999999)[0] == pytest.approx(0.1, abs=1e-4)
    d = sc.reference.at(1.2)[1] - ref.at(1.2)[1], sc.reference.at(1.7)[1] - ref.at(1.7)[1], \
        sc.reference.at(2.1)[1] - ref.at(2.1)[1]
    assert d == pytest.approx((0.05 + 0.01, -0.05 + 0.01, 0.01))
    assert sc.reference.amplitude()[0] >= 0.1
    with pytest.raises(scenario_mod.ScenarioError, match=r"reference\.psi_doublets\[0\]\[2\]: must be greater than 0"):
        scenario_mod.parse(scenario_mod.variant_text().replace("[reference]",
                                                               "[reference]\npsi_doublets = [[0.05, 1.0, 0]]"))


def dataclasses_free_reference(ref):
    """The same reference with only its sinusoids (no offsets, steps, doublets)."""
    return scenario_mod.Reference(ref.sinusoids, (0.0,) * len(ref.offsets))


def test_fixed_gain_baseline_never_adapts_and_starts_at_the_nominal_gains():
    sc = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO)
    from plant_service.linear_gtm import LinearGTM
    op = operating_point(LinearGTM(sc.period_s))
    signs = list(op.design.kp_leading_minor_signs)
    fixed = DiscreteMRAC(op.A, op.B, op.C, signs, MracConfig(adapt=False, init_fraction=1.0))
    adaptive = DiscreteMRAC(op.A, op.B, op.C, signs, MracConfig(init_fraction=1.0))
    theta0 = fixed.Theta.copy()
    assert np.array_equal(theta0, fixed.nominal.theta)
    rng = np.random.default_rng(1)
    for _ in range(200):
        dx, r = rng.normal(size=9) * 0.01, rng.normal(size=2) * 0.01
        a, f = adaptive.step(dx, r), fixed.step(dx, r)
        assert np.array_equal(a.ym, f.ym)                    # the same reference model
    assert np.array_equal(fixed.Theta, theta0)
    assert not np.allclose(adaptive.Theta, theta0)


def synthetic_run(detector_alerts=(), finished=True, e_after=0.1):
    t = np.arange(0, 20, 0.02)
    e = np.where(t >= 10, e_after, 0.01)
    tel = {"tracking/e_theta_deg/t": t, "tracking/e_theta_deg/v": e,
           "tracking/e_psi_deg/t": t, "tracking/e_psi_deg/v": -e / 2,
           "surfaces/elevator_deg/t": t, "surfaces/elevator_deg/v": np.where(t > 15, 20.0, 1.0),
           "surfaces/rudder_deg/t": t, "surfaces/rudder_deg/v": np.zeros_like(t),
           "attitude/phi_deg/t": t, "attitude/phi_deg/v": np.sin(t) * 12}
    alerts = [{"time_s": ts, "onset_s": ts - 1, "kind": kind, "component": comp, "state": 1, "pattern": pattern,
               "source": "detector.damage", "text": "x"} for ts, kind, comp, pattern in
              (a if len(a) == 4 else (*a, 0) for a in detector_alerts)]
    summary = {"run_state": "finished" if finished else "aborted", "samples_received": t.size,
               "samples_missed": 0, "alerts": alerts}
    op = {"input_names": ["elevator_deg", "rudder_deg"], "u0": [1.0, 0.0],
          "design": {"surface_limits_deg": {"elevator_deg": [-30.0, 20.0], "rudder_deg": [-30.0, 30.0]}}}
    sc = spec.parse(SMALL.replace("at_s = 5.0", "at_s = 10.0"), "c.toml").scenarios[0].scenario
    return metrics.compute(sc, tel, summary, op, SERVO_SURFACES, ("theta_rad",))


def test_metrics_from_a_recording():
    m = synthetic_run([(3.0, 1, 0), (12.5, 4, 2)])
    assert m["first_fault_s"] == 10.0
    assert m["tracking_rms_after_fault_deg"]["theta"] == pytest.approx(0.1)
    assert m["tracking_rms_after_fault_deg"]["psi"] == pytest.approx(0.05)
    assert 0.01 < m["tracking_rms_deg"]["theta"] < 0.1
    assert m["max_surface_deflection_deg"]["elevator"] == pytest.approx(19.0)
    assert m["surface_limit_samples"] == {"elevator": 249, "rudder": 0}
    assert m["max_bank_deg"] == pytest.approx(12.0, rel=1e-3)
    assert m["false_alarms"] == 1 and m["detector_alerts"] == 2
    assert m["detection_delay_s"] == pytest.approx(2.5)
    assert m["isolated"] == "ACTUATOR/ELLIB"          # component 2 = servo instance 2


def test_damage_within_one_surface_is_named_by_its_control_channel():
    m = synthetic_run([(12.5, 1, 3)])                 # component 3 = the rudder (ACTUATOR_CHANNELS)
    assert m["isolated"] == "DAMAGE/rudder"
    assert synthetic_run([(12.5, 1, 0)])["isolated"] == "DAMAGE"


def test_an_unisolated_alert_detects_and_the_first_that_names_a_fault_isolates():
    sensor, unisolated, bias = M.FTC_FAULT_KIND_SENSOR, M.FTC_FAULT_PATTERN_UNISOLATED, M.FTC_FAULT_PATTERN_SENSOR_BIAS
    m = synthetic_run([(11.0, sensor, 0, unisolated), (14.5, sensor, 1, bias)])
    assert m["detection_delay_s"] == pytest.approx(1.0) and m["isolation_delay_s"] == pytest.approx(4.5)
    assert m["isolated"] == "SENSOR/theta_rad/SENSOR_BIAS"
    only = synthetic_run([(11.0, sensor, 0, unisolated)])
    assert only["isolated"] == "SENSOR/UNISOLATED" and only["isolation_delay_s"] is None
    passed = [r["passed"] for r in metrics.evaluate((spec.Expectation("isolated", "SENSOR"),
                                                     spec.Expectation("isolated", "SENSOR/theta_rad")), only)]
    assert passed == [True, False]       # the kind is known, the sensor is not


def test_each_fault_is_isolated_by_the_first_new_name_after_its_own_onset():
    """Damage at 10 s, a gyro bias at 50 s: a re-announcement of the damage or a less specific
    DAMAGE does not count; the first new name after each onset must be that fault's."""
    want = (("DAMAGE/aileron/CASE_4", 5.0), ("SENSOR/p_radps/SENSOR_BIAS", 20.0))

    def check(named, onsets=(10.0, 50.0)):
        (result,) = metrics.evaluate((spec.Expectation("each_fault_isolated", want),),
                                     {"fault_onsets_s": list(onsets), "named_alerts": named})
        return result["passed"], result["actual"]

    good = [[10.2, "DAMAGE"], [11.0, "DAMAGE/aileron/CASE_4"], [52.0, "DAMAGE"], [62.0, "SENSOR/p_radps/SENSOR_BIAS"]]
    assert check(good) == (True, [["DAMAGE/aileron/CASE_4", 1.0], ["SENSOR/p_radps/SENSOR_BIAS", 12.0]])
    # the damage first named as the sensor bias (the complaint), or as another case
    assert check([[11.0, "SENSOR/p_radps/SENSOR_BIAS"], [12.0, "DAMAGE/aileron/CASE_4"]])[0] is False
    assert check([[11.0, "DAMAGE/aileron/CASE_3"], [62.0, "SENSOR/p_radps/SENSOR_BIAS"]])[0] is False
    assert check([[16.0, "DAMAGE/aileron/CASE_4"], [62.0, "SENSOR/p_radps/SENSOR_BIAS"]])[0] is False   # late
    assert check([[11.0, "DAMAGE/aileron/CASE_4"]]) == (False, [["DAMAGE/aileron/CASE_4", 1.0], [None, None]])
    assert check(good, onsets=(10.0,))[0] is False                 # two expected, one fault flown


def test_each_fault_isolated_takes_only_label_and_seconds_pairs():
    def with_expectation(value: str) -> str:
        return SMALL.replace("detected_within_s = 3", f"detected_within_s = 3\neach_fault_isolated = {value}", 1)

    cs = spec.parse(with_expectation('[["DAMAGE", 5]]'), "c.toml").scenarios[0]
    assert ("each_fault_isolated", (("DAMAGE", 5.0),)) in [(e.name, e.value) for e in cs.expectations]
    for bad in ('[["DAMAGE"]]', '[["DAMAGE", -1]]', '"DAMAGE"', "[]", '[[5, "DAMAGE"]]'):
        assert "each_fault_isolated" in error_of(with_expectation(bad)), bad


def test_expectations_pass_and_fail_on_the_numbers():
    exp = lambda **kw: tuple(spec.Expectation(k, v) for k, v in kw.items())  # noqa: E731
    good = synthetic_run([(11.0, 1, 0)], e_after=0.02)
    results = metrics.evaluate(exp(finished=True, no_false_alarm=True, detected_within_s=2.0, isolated="DAMAGE",
                                   tracking_rms_after_fault_deg=0.05, max_bank_deg=13.0), good)
    assert all(r["passed"] for r in results), results
    results = metrics.evaluate(exp(detected_within_s=0.5, isolated="ACTUATOR/ELLOB", tracking_rms_after_fault_deg=0.01,
                                   surfaces_within_limits=True, max_surface_deg=10.0, no_alarm=True), good)
    assert not any(r["passed"] for r in results), results
    late = synthetic_run([(3.0, 1, 0)], finished=False)
    results = metrics.evaluate(exp(finished=True, no_false_alarm=True, detected_within_s=100.0,
                                   tracking_rms_deg=1.0), late)
    assert [r["passed"] for r in results] == [False, False, False, False]
    assert math.isnan(float("nan"))


def test_adaptive_over_fixed_ratios():
    from ftc_stack.campaign.report import ratio_after_fault, vector_ratio_after_fault
    adaptive = {"tracking_rms_after_fault_deg": {"theta": 0.3, "psi": 0.04, "phi": None}}
    fixed = {"tracking_rms_after_fault_deg": {"theta": 3.0, "psi": 0.05, "phi": 0.1}}
    assert ratio_after_fault(adaptive, fixed) == pytest.approx(0.8)          # the worst output: ψ
    assert vector_ratio_after_fault(adaptive, fixed) == pytest.approx((0.3**2 + 0.04**2) ** 0.5
                                                                      / (3.0**2 + 0.05**2) ** 0.5)


def test_ambient_turbulence_from_t0_is_not_a_fault_onset():
    base = scenario_mod.DEFAULT_SCENARIO.read_text()        # damage at 30 s
    ambient = '\n[[faults]]\nkind = "wind"\nsigma_w_ftps = 1.0\nat_s = 0.0\n'
    gust = '\n[[faults]]\nkind = "wind"\ndown_ftps = 5.0\nat_s = 20.0\n'
    assert metrics.first_onset_s(scenario_mod.parse(base + ambient)) == 30.0
    assert metrics.first_onset_s(scenario_mod.parse(base + ambient + gust)) == 20.0


def test_a_variant_controller_flies_its_law_and_gets_a_comparison_row():
    from ftc_stack.campaign.report import controller_table
    c = spec.parse(SMALL.replace('controllers = ["adaptive", "fixed"]',
                                 'controllers = ["adaptive", "fixed", "continuous", "sensor", "disturbance", '
                                 '"inverse"]'),
                   "c.toml")
    by_controller = {cs.controller: cs.scenario for cs in c.scenarios if cs.entry == "a"}
    assert by_controller["continuous"].loop.law == "continuous" and by_controller["adaptive"].loop.law == "discrete"
    assert by_controller["sensor"].loop.law == "sensor" and by_controller["disturbance"].loop.law == "disturbance"
    assert by_controller["inverse"].loop.law == "inverse"
    assert by_controller["continuous"].fcc.adapt
    metrics = {"tracking_rms_after_fault_deg": {"theta": 0.5, "psi": 0.1}, "tracking_rms_last_60s_deg": {"theta": 0.2},
               "max_bank_deg": 3.0, "max_surface_deflection_deg": {"elevator_deg": 2.0, "rudder_deg": 4.0}}
    metrics["true_tracking_rms_after_fault_deg"] = {"theta": 0.3, "psi": 0.1}
    fixed = {**metrics, "tracking_rms_after_fault_deg": {"theta": 1.0, "psi": 1.0},
             "true_tracking_rms_after_fault_deg": {"theta": 2.0, "psi": 0.1}}
    rows = controller_table([{"entry": "a", "controller": "continuous", "status": "passed", "metrics": metrics},
                             {"entry": "a", "controller": "fixed", "status": "passed", "metrics": fixed},
                             {"entry": "b", "controller": "adaptive", "status": "passed", "metrics": metrics}])
    assert set(rows) == {"a"}                                   # b has no variant: no row
    assert rows["a"]["continuous"]["ratio_after_fault_over_fixed"] == pytest.approx(0.5)
    assert rows["a"]["continuous"]["true_ratio_after_fault_over_fixed"] == pytest.approx(1.0)   # worst: ψ
    assert rows["a"]["continuous"]["max_surface_deflection_deg"] == 4.0
    assert rows["a"]["fixed"]["ratio_after_fault_over_fixed"] is None
