"""Node logic that needs no bus: sample bookkeeping, with a stand-in for BusNode (pure logic only)."""

import numpy as np
import pytest

from detector_service.node import DetectorNode
from ftc_bus import messages
from ftc_bus.codec import Codec
from ftc_stack import scenario as scenario_mod
from ground_station.node import GroundStationNode
from plant_service.trim import model_for, operating_point

SC = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO)
OP = operating_point(model_for(SC.plant_config()))


class RecordingBus:
    """Records what a node publishes, as decoded messages per key."""

    def __init__(self):
        self.codec = Codec(1, messages.COMP_DETECTOR)
        self.published: list[tuple[str, list]] = []

    def subscribe(self, *args, **kwargs):
        pass

    def subscribe_states(self, *args, **kwargs):
        pass

    def watch_liveliness(self, *args, **kwargs):
        pass

    def put(self, key, payload):
        self.published.append((key, self.codec.decode(payload)))


class NullStream:
    def set_time(self, *a, **k):
        pass

    def log(self, *a, **k):
        pass

    def send_columns(self, *a, **k):
        pass


def states(times_usec):
    x0 = OP.x0.copy()
    return [messages.PlantState.from_vector(t, x0, elevator_deg=0.5) for t in times_usec]


def test_detector_pairs_each_state_with_the_surfaces_reported_next_and_alerts_a_lost_sample():
    bus = RecordingBus()
    node = DetectorNode(SC.detector_node_config(), OP, bus)
    T = SC.period_usec
    times = [0, T, 2 * T, 5 * T, 6 * T]             # 3T and 4T never arrive
    for s in states(times):
        node._on_state(s)
    residuals = [msgs for key, msgs in bus.published if key.endswith("/residuals")]
    assert len(residuals) == 3                        # pairs (0, T), (T, 2T), (5T, 6T)
    assert node.tracker.missed == 2
    alerts = [messages.decode_alert(msgs) for key, msgs in bus.published if key.endswith("/alerts")]
    assert len(alerts) == 1 and alerts[0].kind == bus.codec.messages.FTC_FAULT_KIND_SAMPLE_LOST
    assert alerts[0].onset_usec == 3 * T
    node._on_state(states([8 * T])[0])               # a second loss is counted, not alerted again
    assert node.tracker.missed == 3
    assert len([k for k, _ in bus.published if k.endswith("/alerts")]) == 1
    node._on_state(states([8 * T])[0])               # a repeated sample is rejected as stale
    assert node.bus.codec.rejections["stale_sample"] == 1


def test_ground_station_counts_and_alerts_lost_samples_once(tmp_path):
    bus = RecordingBus()
    printed = []
    node = GroundStationNode(SC.run_config(), bus, NullStream(), tmp_path, print_alert=printed.append)
    v = node.vehicles[SC.vehicle_id]
    T = SC.period_usec
    for s in states([0, T, 4 * T, 5 * T, 9 * T]):
        node._count_state(v, s.time_usec)
    assert v.tracker.received == 5 and v.tracker.missed == 5
    assert len(v.alerts) == 1 and "samples lost" in v.alerts[0]["text"] and len(printed) == 1
    assert node._count_state(v, 9 * T) is False and v.tracker.received == 5       # a repeat: not counted


def test_the_ground_station_keeps_each_vehicle_apart(tmp_path):
    """Frames of vehicle 2 on vehicle 1's keys are rejected, not recorded as vehicle 1's; two
    scenarios with one vehicle id are refused."""
    import dataclasses
    other = dataclasses.replace(SC, vehicle_id=2)
    bus = RecordingBus()
    bus.codec = Codec(255, messages.COMP_GROUND_STATION, accept_system_ids={1, 2})
    node = GroundStationNode([SC.run_config(), other.run_config()], bus, NullStream(), tmp_path)
    state = states([0])[0]
    node._on("ftc/1/plant/state", bus.codec.decode(messages.encode_state(Codec(2, messages.COMP_PLANT), state)))
    node._on("ftc/2/plant/state", bus.codec.decode(messages.encode_state(Codec(2, messages.COMP_PLANT), state)))
    assert node.vehicles[1].tracker.received == 0 and node.vehicles[2].tracker.received == 1
    assert bus.codec.rejections["vehicle_mismatch"] == 1
    assert node.vehicles[2].out_dir == tmp_path / "vehicle-2"
    with pytest.raises(ValueError, match="distinct vehicle ids"):
        GroundStationNode([SC.run_config(), SC.run_config()], bus, NullStream(), tmp_path)


def test_detector_publishes_the_identified_damaged_model():
    """Once a second (and on every decision): Â(2), B̂(2), f̂0(2) of the coupled detector, as the
    operator's view of the identified model; it decodes to what the core holds (float32 fields)."""
    bus = RecordingBus()
    node = DetectorNode(SC.detector_node_config(), OP, bus)
    T = SC.period_usec
    every = int(round(1.0 / SC.period_s))
    for s in states([k * T for k in range(every + 2)]):
        node._on_state(s)
    models = [msgs for key, msgs in bus.published if key.endswith("/detector/model")]
    assert len(models) == 2                          # at the first processed sample and one second later
    t, A, B, f0 = messages.decode_identified_model(models[-1], 9, len(SC.detector.inputs))
    A_core, B_core, f0_core = node.system.damage.identified_damaged_model()
    assert t == every * T
    np.testing.assert_allclose(A, A_core, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(B, B_core, rtol=1e-6, atol=1e-7)
    assert A.shape == (9, 9) and B.shape == (9, 2) and f0.shape == (9,)
    with pytest.raises(messages.DecodeError, match="bad_model|rows"):
        messages.decode_identified_model(models[-1][:5], 9, 2)


def test_a_flapping_decision_is_rate_limited_by_the_node():
    """The core's decision flips on every sample (a stand-in for the pure core): the node publishes
    at most 3 decision alerts per 10 s of flight and counts the rest."""
    from detector_service.core import DetectorOutput
    from detector_service.decision import Decision, Status

    class Flapping:
        def __init__(self, real):
            self.real, self.decision, self.state_scale, self.u0 = real, real.decision, real.state_scale, real.u0

        def step(self, dx, du):
            out = self.real.step(dx, du)
            status = Status.DAMAGED if self.decision.k % 2 else Status.HEALTHY
            return DetectorOutput(out.healthy_residual, out.damaged_residual,
                                  Decision(status, True, 0.0, 0.0, self.decision.k))

        def identified_damaged_model(self):
            return self.real.identified_damaged_model()

    bus = RecordingBus()
    node = DetectorNode(SC.detector_node_config(), OP, bus)
    node.system.damage = Flapping(node.system.damage)
    for s in states([k * SC.period_usec for k in range(41)]):
        node._on_state(s)
    alerts = [messages.decode_alert(msgs) for key, msgs in bus.published if key.endswith("/alerts")]
    assert len(alerts) == 3 and node.limiter.suppressed >= 36


def test_detector_tells_the_kinematic_bank_how_many_samples_were_lost_before_each():
    """The kinematic rows need no command: the state before a loss is still used, and the one after
    it comes with the number lost (its residual spans the gap). A recording stand-in for the bank."""
    from detector_service.kinematic_bank import KinematicDecision

    class RecordingBank:
        def __init__(self):
            self.calls = []

        def step(self, z, lost=0, position_ned_ft=None):
            self.calls.append((z[0], lost))
            return KinematicDecision(None, False, 0.0, 0.0, None)

    node = DetectorNode(SC.detector_node_config(), OP, RecordingBus())
    node.system.kinematic = bank = RecordingBank()
    T = SC.period_usec
    x0 = OP.x0.copy()
    for k in (0, 1, 2, 5, 6, 7):                     # 3T and 4T never arrive
        node._on_state(messages.PlantState.from_vector(k * T, x0 + ([k] + [0.0] * (len(x0) - 1))))
    assert bank.calls == [(x0[0] + k, lost) for k, lost in ((0, 0), (1, 0), (2, 0), (5, 2), (6, 0))]


def test_the_fcc_status_says_how_much_of_the_bank_reference_the_heading_loop_added():
    """flight_gtm.toml flies heading through the bank (r_φ −= kψ eψ(k−1)): the status's r3 is the
    schedule's, bank_from_heading_rad the loop's correction, as the controller applied it."""
    from fcc_service.node import FccNode
    sc = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO.with_name("flight_gtm.toml"))
    op = operating_point(model_for(sc.plant_config()))
    bus = RecordingBus()
    fcc = FccNode(sc.fcc_node_config(), op, bus)
    x0 = op.x0.copy()
    psi = op.state_names.index("psi_rad")
    for k in range(3):
        x = x0.copy()
        x[psi] += np.radians(1.0)                  # 1° right of the heading the reference asks for
        fcc._on_state("ftc/1/plant/state", messages.decode_state_payload(bus.codec, messages.encode_state(
            bus.codec, messages.PlantState.from_vector(k * sc.period_usec, x))))
    statuses = [messages.FCC_STATUS.decode(msgs)[1] for key, msgs in bus.published if key.endswith("/status")]
    assert len(statuses) == 3 and statuses[0]["bank_from_heading_rad"] == 0.0     # eψ(−1) = 0
    last = statuses[-1]
    assert last["bank_from_heading_rad"] == pytest.approx(fcc.controller.bank_from_heading_rad, abs=1e-6)
    assert last["bank_from_heading_rad"] == pytest.approx(-2.0 * statuses[-2]["e2_rad"], rel=1e-5)
    assert last["bank_from_heading_rad"] < -0.01                                  # a left bank, ≈ 2° of it
    assert last["r3_rad"] == pytest.approx(sc.reference.at(2 * sc.period_s)[2], abs=1e-6)


class RecordingMonitor:
    """Stands in for the actuator monitor: records the (servo command, positions) pairs it is given."""

    def __init__(self, trim_command):
        self.trim_command, self.calls, self.rejected = trim_command, [], 0

    def step(self, command, positions):
        self.calls.append((float(command[0]), positions))
        return []


@pytest.mark.parametrize("clock", ["lockstep", "realtime"])
def test_detector_pairs_each_position_report_with_its_command_whatever_the_bus_order(clock):
    """The position reports of sample k+1 go to the actuator monitor with the FCC's answer to
    sample k. In lockstep the plant waited for that answer, so a report waits for it however many
    later states come first, and goes on with the previous command only once a later answer shows
    the FCC skipped the sample; in real time it waits COMMAND_WAIT_SAMPLES states."""
    from detector_service import node as node_mod

    gtm = scenario_mod.variant_text(scenario_mod.DEFAULT_SCENARIO.with_name("flight_gtm.toml"), clock=clock)
    sc = scenario_mod.parse(gtm)
    node = DetectorNode(sc.detector_node_config(), operating_point(model_for(sc.plant_config())), RecordingBus())
    node.system.actuators = monitor = RecordingMonitor(node.system.actuators.trim_command)
    T = sc.period_usec
    fcc = Codec(1, messages.COMP_FCC)
    x0 = np.array(node.x0)
    servo = (0.0,) * len(messages.MONITORED_SERVOS)

    def command(k, elevator_deg):
        cmd = messages.ActuatorCommand(k * T, elevator_deg=elevator_deg, aileron_deg=0.0, rudder_deg=0.0)
        node._handle("command", fcc.decode(messages.encode_actuators(fcc, cmd, True)))

    for k in range(6):                                # states 0..5 come before any command
        node._on_state(messages.PlantState.from_vector(k * T, x0, servo_deg=servo))
    waited = node_mod.COMMAND_WAIT_SAMPLES
    assert len(monitor.calls) == (0 if clock == "lockstep" else 5 - waited)
    if clock == "realtime":
        return
    command(0, 1.0)                                   # the answer to sample 0: report 1 goes on
    assert [c for c, _ in monitor.calls] == [pytest.approx(1.0)]
    command(2, 3.0)                                   # no answer to sample 1 will come
    assert [c for c, _ in monitor.calls] == [pytest.approx(v) for v in (1.0, 1.0, 3.0)]
    assert node.bus.codec.rejections["command_missing"] == 1
