"""The FCC's operator interface: MAVLink parameters, the bus setpoint, and the checkpoint that lets
a killed FCC resume (units on the pure parts; one multi-process run over Zenoh)."""

import contextlib
import json
import math
import threading
import time

import numpy as np
import pytest

from fcc_service import checkpoint, parameters
from fcc_service.controller import LAWS, FlightController, LoopConfig
from fcc_service.law import ControlLaw
from fcc_service.mrac import MracConfig
from ftc_bus import keys, messages, session
from ftc_bus.codec import Codec
from ftc_stack.launcher import Stack
from ftc_stack.scenario import parse
from plant_service.linear_gtm import LinearGTM
from plant_service.trim import model_for, operating_point, plant_core_for

OP = operating_point(LinearGTM(0.02))


def controller():
    return FlightController(OP, None, MracConfig(gamma_fraction=0.3))


def test_parameters_set_get_and_refuse():
    ctl = controller()
    p = parameters.Parameters(ctl)
    assert set(p.names) >= {"FTC_ADAPT", "FTC_GAMMA_SCL", "FTC_DEADZONE", "FTC_SIGMA0", "FTC_REF_SRC"}
    assert all(len(n) <= 16 for n in p.names)
    assert p.set("FTC_ADAPT", 0.0) is None and ctl.mrac.adapt is False
    assert p.set("FTC_GAMMA_SCL", 0.5) is None
    assert np.allclose(ctl.mrac.Ds, 0.5 * ctl.mrac.Ds_design)
    for name, value, why in (("FTC_GAMMA_SCL", 1.5, "outside"), ("FTC_GAMMA_SCL", math.nan, "outside"),
                             ("FTC_ADAPT", 0.5, "whole numbers"), ("FTC_NOPE", 1.0, "unknown parameter")):
        assert why in p.set(name, value)
    assert p.get("FTC_GAMMA_SCL") == 0.5 and np.allclose(ctl.mrac.Ds, 0.5 * ctl.mrac.Ds_design)   # unchanged


def test_attitude_setpoint_is_a_reference_from_trim():
    x0 = OP.x0.copy()
    names = OP.state_names
    trim = {n: x0[names.index(n)] for n in ("phi_rad", "theta_rad", "psi_rad")}
    q = messages.euler_to_quaternion(trim["phi_rad"] + 0.01, trim["theta_rad"] + 0.03, trim["psi_rad"] - 0.05)
    r = parameters.attitude_reference(q, x0, names, 3)
    assert np.allclose(r, [0.03, -0.05, 0.01], atol=1e-9)
    with pytest.raises(ValueError, match="not a unit quaternion"):
        parameters.attitude_reference((0.0, 0.0, 0.0, 0.0), x0, names, 3)
    far = messages.euler_to_quaternion(trim["phi_rad"], trim["theta_rad"] + math.radians(40), trim["psi_rad"])
    with pytest.raises(ValueError, match="beyond"):
        parameters.attitude_reference(far, x0, names, 3)


def _fly_with_a_gap(gap_s: float, fade_s: float):
    """The operator scenario flown by the pure cores with the FCC gone from 10 s for gap_s (the
    plant at trim meanwhile, as in its safe hold). Returns (time_s, |e_θ| deg, saturated) after the gap."""
    sc = parse(SCENARIO.replace("gamma_fraction = 0.3", f"gamma_fraction = 0.3\nreengage_fade_s = {fade_s}"))
    model = model_for(sc.plant_config())
    plant = plant_core_for(sc.plant_config(), model)
    ctl = FlightController(operating_point(model), sc.loop, sc.fcc)
    gone, back = round(10.0 / sc.period_s), round((10.0 + gap_s) / sc.period_s)
    rows = []
    for k in range(sc.samples):
        state = plant.sample()
        if gone <= k < back:
            plant.advance(np.array(model.u_trim, dtype=float))
            continue
        if k == back:
            ctl.reengage(state.vector(), {n: getattr(state, n) for n in ctl.input_names})
        step = ctl.step(state.vector(), sc.reference.at(k * sc.period_s), state.airspeed_ftps)
        rows.append((k * sc.period_s, abs(math.degrees(step.mrac.e[0])), step.saturated))
        plant.advance(np.array([step.commands.get(n, u) for n, u in zip(model.input_names, model.u_trim)]))
    t, e, saturated = np.array(rows).T
    return t[t >= 10.0 + gap_s], e[t >= 10.0 + gap_s], saturated[t >= 10.0 + gap_s]


@pytest.mark.parametrize("gap_s", [4.6, 8.0, 15.0])
def test_a_long_gap_is_flown_back_to_the_reference_without_saturating(gap_s):
    """After the FCC's gap the reference fades from the measured attitude to the schedule
    (controller.py, re-engagement). A step back onto the schedule (fade 0) asks Wm = 1/z for the
    whole drift in one sample: the surfaces saturate and keep chattering between their limits."""
    t, e, saturated = _fly_with_a_gap(gap_s, 1.0)
    assert not saturated[t > t[0] + 1.0].any() and e[t > t[0] + 10.0].max() < 1e-3
    t, e, saturated = _fly_with_a_gap(gap_s, 0.0)
    assert saturated[t > t[0] + 10.0].sum() > 100 and e[t > t[0] + 10.0].max() > 0.05


def test_checkpoint_round_trip_and_refusals(tmp_path):
    ctl = controller()
    for k in range(50):
        ctl.step(OP.x0.copy() + 1e-3 * np.sin(k), np.array([0.01, -0.02]))
    print_ = checkpoint.fingerprint(OP, MracConfig())
    path = tmp_path / "cp.pkl"
    checkpoint.save(path, print_, {"controller": ctl, "last_time_usec": 980000})
    saved = checkpoint.load(path, print_)
    assert saved["last_time_usec"] == 980000
    assert np.array_equal(saved["controller"].mrac.Theta, ctl.mrac.Theta)
    a = saved["controller"].step(OP.x0.copy(), np.zeros(2))
    b = ctl.step(OP.x0.copy(), np.zeros(2))
    assert np.array_equal(a.mrac.du, b.mrac.du)                      # resumes exactly
    with pytest.raises(checkpoint.CheckpointError, match="another configuration"):
        checkpoint.load(path, checkpoint.fingerprint(OP, MracConfig(gamma_fraction=0.2)))
    (tmp_path / "bad.pkl").write_bytes(b"not a pickle")
    with pytest.raises(checkpoint.CheckpointError, match="unreadable"):
        checkpoint.load(tmp_path / "bad.pkl", print_)
    with pytest.raises(checkpoint.CheckpointError, match="no checkpoint"):
        checkpoint.load(tmp_path / "none.pkl", print_)


SCENARIO = """
[scenario]
name = "operator"
model = "linear"
period_s = 0.02
duration_s = 40.0
[reference]
theta = [[0.0698, 0.1, 0.0]]
psi = [[-0.1396, 0.15, 0.0]]
[fcc]
gamma_fraction = 0.3
[detector.damage]
healthy_threshold = 1.0
damaged_threshold = 1.0
[lockstep]
timeout_s = 30.0
"""


class Operator:
    """A ground-station-side session: sends to the FCC, collects PARAM_VALUE and FCC status."""

    def __init__(self, hub: str):
        self.session = session.open_session(session.embedded(is_hub=False, hub=hub))
        self.codec = Codec(messages.GROUND_STATION_SYSTEM_ID, messages.COMP_GROUND_STATION)
        self.values, self.status, self.elevator = [], {}, []
        self.lock = threading.Lock()
        self.subs = [self.session.declare_subscriber(keys.fcc_params(1), self._on_param),
                     self.session.declare_subscriber(keys.fcc_status(1), self._on_status),
                     self.session.declare_subscriber(keys.state(1), self._on_state)]

    def _on_state(self, sample):
        s = messages.decode_state(self.codec.decode(sample.payload.to_bytes()))
        with self.lock:
            self.elevator.append((s.time_usec / 1e6, s.elevator_deg))   # the surface the plant held

    def _on_param(self, sample):
        for msg in self.codec.decode(sample.payload.to_bytes()):
            with self.lock:
                self.values.append((messages.char_field(msg.param_id), msg.param_value))

    def _on_status(self, sample):
        t, values = messages.FCC_STATUS.decode(self.codec.decode(sample.payload.to_bytes()))
        with self.lock:
            self.status = {"t": t / 1e6, **values}

    def send(self, msg):
        self.session.put(keys.command(1, "fcc"), self.codec.encode(msg))

    def wait_for(self, predicate, what: str, timeout_s=60.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if predicate(self):
                    return
            time.sleep(0.02)
        raise AssertionError(f"timed out waiting for {what}; status {self.status}, values {self.values[-5:]}")

    def close(self):
        for s in self.subs:
            s.undeclare()
        self.session.close()


@contextlib.contextmanager
def operator_flight(tmp_path, scenario_text: str, **stack_options):
    """A stack flying `scenario_text` and an Operator on its bus, 3 s into the flight. The Operator
    is on the bus before the stack starts (Zenoh connects once the plant's hub listens): a lockstep
    flight can be over in two seconds, before an Operator opened afterwards would see it."""
    path = tmp_path / "operator.toml"
    path.write_text(scenario_text)
    stack = Stack(str(path), tmp_path / "run", **stack_options)
    op = None
    try:
        op = Operator(stack.hub)
        stack.start()
        op.wait_for(lambda o: o.status.get("t", 0) >= 3.0, "3 s of flight")
        yield stack, op
    finally:
        if op is not None:
            op.close()
        stack.stop()


@pytest.mark.slow
def test_parameters_and_setpoint_over_the_bus(tmp_path):
    # 100 s of lockstep flight (≈ 8 s of wall time): the Operator's connection (Zenoh retries it
    # every 1-4 s until the plant's hub listens) and its requests are well inside the flight
    with operator_flight(tmp_path, SCENARIO.replace("duration_s = 40.0", "duration_s = 100.0")) as (stack, op):
        m = op.codec.messages
        op.send(m.MAVLink_param_request_list_message(1, 1))
        op.wait_for(lambda o: len(o.values) >= 7, "the parameter list")
        assert {n for n, _ in op.values} >= {"FTC_ADAPT", "FTC_DEADZONE", "FTC_REF_SRC"}
        op.send(m.MAVLink_param_set_message(1, 1, b"FTC_GAMMA_SCL", 7.0, m.MAV_PARAM_TYPE_REAL32))
        op.wait_for(lambda o: ("FTC_GAMMA_SCL", 1.0) in o.values, "the refused value echoed unchanged")
        x0, names = OP.x0.copy(), OP.state_names
        q = messages.euler_to_quaternion(x0[names.index("phi_rad")], x0[names.index("theta_rad")] + 0.035,
                                         x0[names.index("psi_rad")])
        op.send(m.MAVLink_set_attitude_target_message(0, 1, 1, 0, [0.0, 0.0, 0.0, 0.0], 0, 0, 0, 0))   # refused
        op.send(m.MAVLink_set_attitude_target_message(0, 1, 1, 0, q, 0, 0, 0, 0))
        op.send(m.MAVLink_param_set_message(1, 1, b"FTC_REF_SRC", 1.0, m.MAV_PARAM_TYPE_REAL32))
        op.wait_for(lambda o: abs(o.status.get("r1_rad", 0) - 0.035) < 1e-6, "the setpoint as reference")
        codes = stack.wait(timeout_s=300)
    assert codes["plant"] == 0 and codes["fcc"] == 0, codes
    fcc_log = (tmp_path / "run" / "fcc.log").read_text()
    assert "setpoint_refused" in fcc_log and "param_refused" in fcc_log and "Traceback" not in fcc_log


@pytest.mark.slow
def test_a_killed_fcc_puts_the_plant_in_safe_hold_and_a_restarted_one_resumes(tmp_path):
    """Issue 8: FCC lost -> the plant holds trim from the first unanswered sample and the ground
    station alerts (CRITICAL); restarted -> resumes from its checkpoint (adapted parameters and
    operator settings kept), re-engages from the measured state, the plant leaves the hold, the run
    completes with no sample lost."""
    with operator_flight(tmp_path, SCENARIO, fcc_checkpoint=True) as (stack, op):
        m = op.codec.messages
        op.send(m.MAVLink_param_set_message(1, 1, b"FTC_DEADZONE", 1e-9, m.MAV_PARAM_TYPE_REAL32))
        op.wait_for(lambda o: any(n == "FTC_DEADZONE" and v > 0 for n, v in o.values), "the dead zone set")
        op.wait_for(lambda o: o.status.get("t", 0) >= 10.0, "10 s of flight")
        stack.kill("fcc")
        with op.lock:
            killed_status = dict(op.status)
        time.sleep(1.5)                                      # the plant flies on in its hold meanwhile
        stack.resume_fcc()
        op.values.clear()
        op.wait_for(lambda o: o.status.get("t", 0) >= killed_status["t"] + 5.0, "flight after the restart")
        op.send(m.MAVLink_param_request_read_message(1, 1, b"FTC_DEADZONE", -1))
        op.wait_for(lambda o: any(n == "FTC_DEADZONE" and v > 0 for n, v in o.values), "the dead zone kept")
        codes = stack.wait(timeout_s=300)
    assert codes["plant"] == 0 and codes["fcc"] == 0, codes
    run = tmp_path / "run"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["samples_missed"] == 0 and summary["run_state"] == "finished"   # the hold's samples too
    texts = [a["text"] for a in summary["alerts"]]
    # the ground station's alert (how soon after the kill: bench/bench_fault_tolerance.py)
    assert any(a["text"] == "FCC LOST: liveliness token gone" and a["severity"] == 2 for a in summary["alerts"])
    assert any(t.startswith("SAFE HOLD:") for t in texts) and any(t.startswith("FCC BACK") for t in texts)
    assert any(t.startswith("SAFE HOLD END") for t in texts)
    plant_log = (run / "plant.log").read_text()
    stats = json.loads(plant_log.split("run stats ", 1)[1].splitlines()[0])
    (hold,) = stats["safe_holds"]
    assert hold["samples_after_last_answer"] <= 2                                   # within two samples
    fcc_log = (run / "fcc.log").read_text()
    resumed_at = float(fcc_log.split("resumed from ", 1)[1].split(" at t=", 1)[1].split(" s", 1)[0])
    assert resumed_at <= hold["start_s"] <= resumed_at + 0.04 and hold["samples"] >= 50   # the checkpoint's sample
    tel = dict(np.load(run / "telemetry.npz"))
    t = tel["tracking/e_theta_deg/t"]
    assert np.all(np.diff(t) > 0)                                                   # every status once
    # no FCC through the hold; only a new FCC's answers in the samples before the plant saw its token
    # (they came too late to be used: the plant had flown those samples at trim)
    in_hold = t[(t > hold["start_s"]) & (t < hold["end_s"])]
    assert np.all(in_hold >= hold["end_s"] - 0.1), in_hold
    # surfaces at trim through the hold (the plant's surface sensors report what it held)
    ts, elev = np.array(op.elevator).T
    in_hold = (ts > hold["start_s"] + 0.01) & (ts <= hold["end_s"])
    assert np.ptp(elev[in_hold]) < 1e-9 and abs(elev[in_hold][0] - OP.u0[0]) < 1e-9
    # resumed, not restarted: it started from the checkpoint of the sample before the hold (above) and
    # kept the operator's dead zone (a fresh FCC has 0; checked over the bus before the run ended);
    # that the checkpoint restores Θ, Ψ exactly: test_checkpoint_round_trip_and_refusals
    # the aircraft drifted off the reference in the hold; the reference fades back to it from the
    # measured attitude (test_a_long_gap_is_flown_back_to_the_reference_without_saturating): no
    # surface at a limit from 1 s after the hold, and tracking as before it
    e = np.abs(tel["tracking/e_theta_deg/v"])
    assert e[t > hold["end_s"] - 0.1][0] < 1e-3                                     # bumpless
    saturated = tel["fcc/saturated_samples/v"][tel["fcc/saturated_samples/t"] > hold["end_s"] + 1.0]
    assert saturated.max() == saturated.min()
    assert e[(t > hold["end_s"] + 5.0) & (t < hold["end_s"] + 10.0)].max() < 1e-3
    assert "re-engaged" in fcc_log and "Traceback" not in fcc_log


@pytest.mark.parametrize("law", LAWS)
def test_every_law_implements_the_control_law_interface(law):
    """Each fcc.law is a ControlLaw: it steps, re-engages from a measured output (the reference
    model restarts there: bumpless, e = 0 at the next sample), reports its norms, scales its
    adaptation gain from the design value and back, and has one mode unless it is chapter 10's."""
    ctl = FlightController(OP, LoopConfig(law=law), MracConfig(gamma_fraction=0.3))
    mrac = ctl.mrac
    assert isinstance(mrac, ControlLaw) and mrac.M == 2
    x = OP.x0.copy()
    for k in range(5):
        ctl.step(x + 1e-3 * np.sin(k), np.array([0.01, -0.02]))
    norms = mrac.parameter_norms()
    assert set(norms) == {"theta_norm", "psi_norm", "theta2_norm"} and all(np.isfinite(list(norms.values())))
    design_gain = np.copy(getattr(mrac, f"{mrac.ADAPTATION_GAIN}_design"))
    mrac.scale_adaptation(0.5)
    assert np.allclose(getattr(mrac, mrac.ADAPTATION_GAIN), 0.5 * design_gain)
    mrac.scale_adaptation(1.0)
    assert np.allclose(getattr(mrac, mrac.ADAPTATION_GAIN), design_gain)
    if law != "piecewise":
        with pytest.raises(ValueError, match="one mode"):
            mrac.set_mode(1)
    offset = np.array([0.002, -0.001])
    mrac.reengage(offset)
    dx = np.linalg.lstsq(ctl.C, offset, rcond=None)[0]     # a state whose output is the offset
    step = mrac.step(dx, np.zeros(2))
    np.testing.assert_allclose(step.ym, offset, rtol=1e-9)           # the reference model restarts at Δy
    if law != "sensor":                      # the sensor law's e is through its sensor estimates (θky(0) ≠ 1)
        np.testing.assert_allclose(step.e, 0.0, atol=1e-9)
