"""The actuator monitor alone (pure): the servos the plant flies, failed by the plant's own failure
model, against the monitor's bank of pattern models."""

import json
from collections import deque

import numpy as np
import pytest

from detector_service.actuator_monitor import ActuatorMonitor, ActuatorSettings, MonitorConfig, Pattern, servo_commands
from ftc_bus.messages import MONITORED_SERVOS
from ftc_aircraft import servos
from plant_service.faults import ActuatorFault
from plant_service.gtm import actuators
from plant_service.gtm.model import PARAMS

T_S, SUBSTEPS = 0.03, 6
SPEC = servos.spec(actuators.description(json.loads(PARAMS.read_text())), T_S / SUBSTEPS)
MONITORED = [actuators.SERVO_SURFACES.index(s) for s in MONITORED_SERVOS]
TRIM = (2.0, 0.0, 0.0)


def commands(k: int) -> np.ndarray:
    t = k * T_S
    return servo_commands(2.0 + 1.0 * np.sin(0.7 * t), 2.0 * np.sin(1.3 * t), 0.8 * np.sin(0.9 * t))


def fly(samples: int, schedule=(), config: MonitorConfig | None = None, lose=()):
    """schedule: (sample, {surface: ActuatorFault} or None) switches; lose: samples whose report is lost.
    Returns the monitor and its events as (sample, event)."""
    monitor = ActuatorMonitor(SPEC, SUBSTEPS, servo_commands(*TRIM), config or ActuatorSettings().in_samples(T_S))
    state = actuators.initial(SPEC, servo_commands(*TRIM))
    sensed = deque([state.position] * (SPEC.sensor_delay_steps + 1))
    switches, failures, events = dict(schedule), None, []
    for k in range(samples):
        failures = switches.get(k, failures)
        cmd = commands(k)
        for _ in range(SUBSTEPS):
            state, _seen = actuators.step(SPEC, state, cmd, failures)
            sensed.append(state.position)
            sensed.popleft()
        report = None if k + 1 in lose else sensed[0][MONITORED]
        events += [(k + 1, e) for e in monitor.step(cmd, report)]
    return monitor, events


def test_healthy_servos_raise_nothing_and_the_model_matches_the_plant():
    monitor, events = fly(2000)
    assert events == []
    assert monitor.max_healthy_mean_deg < 1e-6


def test_a_locked_elevator_segment_is_isolated_with_its_onset():
    _m, events = fly(1600, [(1000, {"ELLOB": ActuatorFault("lock")})])
    failed = [(k, e) for k, e in events if e.failed]
    assert failed, events
    k, e = failed[0]
    assert {x.servo for _k, x in failed} == {"ELLOB"} and e.component == 1 + MONITORED_SERVOS.index("ELLOB")
    assert e.pattern is Pattern.LOCK_IN_PLACE and e.confidence > 0.9
    assert abs(e.onset_sample - 1001) <= 2 and k > e.onset_sample
    assert not any(not x.failed for _k, x in events)     # the command passes the lock position: never cleared


@pytest.mark.parametrize("surface, value, limit", [("RUDU", 1.0, "upper"), ("AILL", -1.0, "lower")])
def test_a_hard_over_is_isolated_at_its_stop(surface, value, limit):
    _m, events = fly(1200, [(1000, {surface: ActuatorFault("hard_over", value)})])
    (k, e), = events
    i = actuators.SERVO_SURFACES.index(surface)
    assert e.servo == surface and e.pattern is Pattern.HARD_OVER and e.failed
    assert e.position_deg == pytest.approx(getattr(SPEC, limit)[i])
    assert abs(e.onset_sample - 1001) <= 1 and k - e.onset_sample <= 12      # persistence 10 samples


def test_a_floating_aileron_is_isolated():
    _m, events = fly(1200, [(1000, {"AILR": ActuatorFault("float")})])
    (k, e), = events
    assert e.servo == "AILR" and e.pattern is Pattern.FLOAT


def test_two_servos_failing_together_are_isolated_separately():
    _m, events = fly(1400, [(1000, {"ELROB": ActuatorFault("lock"), "RUDL": ActuatorFault("hard_over", -1.0)})])
    patterns = {e.servo: e.pattern for _k, e in events if e.failed}
    assert patterns == {"ELROB": Pattern.LOCK_IN_PLACE, "RUDL": Pattern.HARD_OVER}


def test_a_cleared_failure_is_cleared_once_the_data_contradict_it():
    _m, events = fly(1700, [(1000, {"RUDU": ActuatorFault("lock")}), (1300, None)])
    states = [(e.servo, e.failed) for _k, e in events]
    assert states == [("RUDU", True), ("RUDU", False)]
    cleared_at = events[1][0]
    assert 1300 + 60 <= cleared_at < 1300 + 60 + 200       # clear window 60 samples, then a contradiction


def test_lost_and_malformed_reports_keep_the_models_in_step():
    lost = set(range(500, 505)) | {900}
    monitor, events = fly(1200, lose=lost)
    assert events == [] and monitor.max_healthy_mean_deg < 1e-6
    before = monitor.rejected
    for bad in ([np.nan] * len(MONITORED_SERVOS), [1.0, 2.0]):
        assert monitor.step(commands(1200), bad) == []
    assert monitor.rejected == before + 2


def test_bad_monitor_configurations_are_refused():
    for bad in (dict(threshold_deg=0.0), dict(onset_floor_deg=1.0), dict(hysteresis=0.0), dict(persistence_samples=0)):
        with pytest.raises(ValueError):
            MonitorConfig(**{**vars(ActuatorSettings().in_samples(T_S)), **bad})


def test_alert_components_number_the_servos_as_fault_injection_does():
    """component = 1 + index in MONITORED_SERVOS = the servo instance of MAV_CMD_INJECT_FAILURE."""
    assert actuators.SERVO_SURFACES[:len(MONITORED_SERVOS)] == MONITORED_SERVOS
