"""MAVLink codec: round trips of every message the stack uses; malformed input never raises."""

import math
import struct
from dataclasses import replace

import numpy as np
import pytest

from ftc_bus import messages
from ftc_bus.codec import Codec
from ftc_bus.messages import (DETECTOR_RESIDUALS, FCC_STATUS, ActuatorCommand, Alert, Command, DecodeError,
                              PlantState, RunStatus, SampleAck)


@pytest.fixture
def codec():
    return Codec(1, messages.COMP_PLANT, accept_system_ids={1, 255})


STATE = PlantState(time_usec=1_240_000, u_b_ftps=151.2, v_b_ftps=-0.8, w_b_ftps=7.7, p_radps=0.01,
                   q_radps=-0.02, r_radps=0.003, phi_rad=-0.05, theta_rad=0.081, psi_rad=-0.12,
                   north_ft=1234.5, east_ft=-22.0, down_ft=-3.0, airspeed_ftps=151.4, altitude_ft=803.0,
                   elevator_deg=-3.25, aileron_deg=1.5, rudder_deg=7.0, throttle_frac=0.55)


def test_state_round_trip(codec):
    got = messages.decode_state(codec.decode(messages.encode_state(codec, STATE)))
    assert got.time_usec == STATE.time_usec
    np.testing.assert_allclose(got.vector(), STATE.vector(), rtol=1e-6, atol=2e-6)
    assert got.north_ft == pytest.approx(STATE.north_ft, rel=1e-6)
    assert got.airspeed_ftps == pytest.approx(STATE.airspeed_ftps, abs=0.033)   # cm/s field
    assert got.altitude_ft == pytest.approx(STATE.altitude_ft, abs=0.004)       # mm field
    for name in ("elevator_deg", "aileron_deg", "rudder_deg", "throttle_frac"):
        assert getattr(got, name) == pytest.approx(getattr(STATE, name), rel=1e-6)


def test_the_simulators_truth_rides_with_the_state_as_sim_state(codec):
    truth = (-0.04, 0.09, -0.1, 0.011, -0.019, 0.002)          # what the sensors' faults do not touch
    msgs = codec.decode(messages.encode_state(codec, replace(STATE, truth=truth)))
    assert [m.get_type() for m in msgs][-1] == "SIM_STATE"
    got = messages.decode_state(msgs)
    np.testing.assert_allclose(got.truth, truth, rtol=1e-6)
    assert set(got.truth_values()) == {f"true_{n}" for n in messages.TRUTH_FIELDS}
    assert "truth" not in PlantState.channels()                # no sensor fault can address it
    assert messages.decode_state(codec.decode(messages.encode_state(codec, STATE))).truth == ()
    # a non-finite truth is the codec's rejection, not a lost sample
    nan_truth = codec.decode(messages.encode_state(codec, replace(STATE, truth=(math.nan,) + truth[1:])))
    assert messages.decode_state(nan_truth).truth == () and codec.rejections


def test_state_payload_must_be_complete(codec):
    only_odometry = codec.encode(*codec.decode(messages.encode_state(codec, STATE))[:1])
    with pytest.raises(DecodeError) as err:
        messages.decode_state(codec.decode(only_odometry))
    assert err.value.kind == "incomplete_state"


def test_the_consumers_fast_state_path_equals_the_message_objects_path(codec):
    """decode_state_payload reads the bundle straight from its frames: the same PlantState as
    decode_state(codec.decode(...)) with and without truth and servos, the same accepted count."""
    servos = tuple(0.5 * k for k in range(len(messages.MONITORED_SERVOS)))
    truth = (-0.04, 0.09, -0.1, 0.011, -0.019, 0.002)
    for state in (STATE, replace(STATE, truth=truth), replace(STATE, servo_deg=servos, truth=truth)):
        payload = messages.encode_state(codec, state)
        slow, fast = Codec(2, messages.COMP_FCC), Codec(2, messages.COMP_FCC)
        expected = messages.decode_state(slow.decode(payload))
        assert messages.decode_state_payload(fast, payload) == expected
        assert fast.frames_accepted == slow.frames_accepted == (5 if state.truth else 4)
        assert not fast.rejections


def test_a_bundle_off_the_fast_path_is_judged_and_counted_as_decode_would(codec):
    payload = bytearray(messages.encode_state(codec, replace(STATE, truth=(0.0,) * 6)))
    first_len = 12 + payload[1]
    corrupt = bytes(payload[:20]) + bytes([payload[20] ^ 0xFF]) + bytes(payload[21:])     # ODOMETRY's CRC fails
    nan_truth = messages.encode_state(codec, replace(STATE, truth=(math.nan,) * 6))
    foreign = Codec(7, messages.COMP_PLANT)
    cases = {"bad_crc": corrupt, "non_finite": nan_truth, "wrong_system_id": messages.encode_state(foreign, STATE)}
    for kind, bad in cases.items():
        fast = Codec(2, messages.COMP_FCC, accept_system_ids={1})
        try:
            state = messages.decode_state_payload(fast, bad)
        except DecodeError as exc:
            state = exc.kind
        if kind == "non_finite":            # the bad SIM_STATE dropped, the sample kept without truth
            assert state.truth == () and state.time_usec == STATE.time_usec
        else:
            assert state == "incomplete_state"
        assert fast.rejections[kind] >= 1
    assert 10 <= 20 < first_len           # the flipped byte is in ODOMETRY's payload


def test_euler_quaternion_round_trip():
    for phi, theta, psi in [(0.3, -0.2, 2.9), (-1.0, 0.7, -3.0), (0.0, 0.0, 0.0)]:
        q = messages.euler_to_quaternion(phi, theta, psi)
        assert sum(c * c for c in q) == pytest.approx(1.0)
        assert messages.quaternion_to_euler(q) == pytest.approx((phi, theta, psi))


def test_actuators_round_trip_and_scaling(codec):
    cmd = ActuatorCommand(20_000, elevator_deg=-12.5, aileron_deg=3.0, rudder_deg=29.0, throttle_frac=0.6)
    raw = codec.decode(messages.encode_actuators(codec, cmd, lockstep=True))
    assert raw[0].controls[0] == pytest.approx(-12.5 / 30)
    got = messages.decode_actuators(raw)
    assert got.time_usec == 20_000
    for name in ("elevator_deg", "aileron_deg", "rudder_deg", "throttle_frac"):
        assert getattr(got, name) == pytest.approx(getattr(cmd, name), rel=1e-6)


def test_out_of_range_actuator_is_rejected(codec):
    m = codec.messages
    frame = codec.encode(m.MAVLink_hil_actuator_controls_message(0, [1.5] + [0.0] * 15, 0, 0))
    with pytest.raises(DecodeError) as err:
        messages.decode_actuators(codec.decode(frame))
    assert err.value.kind == "out_of_range"


def test_float_arrays_round_trip(codec):
    for layout in (FCC_STATUS, DETECTOR_RESIDUALS):
        values = {f: i * 0.25 - 1 for i, f in enumerate(layout.fields)}
        t, got = layout.decode(codec.decode(layout.encode(codec, 60_000, values)))
        assert t == 60_000
        assert got == pytest.approx(values)


def test_alert_round_trip(codec):
    m = codec.messages
    alert = Alert(time_usec=32_000_000, onset_usec=30_020_000, alert_id=7, severity=m.MAV_SEVERITY_CRITICAL,
                  kind=m.FTC_FAULT_KIND_DAMAGE, state=m.FTC_ALERT_STATE_RAISED, source="detector.damage",
                  text="DAMAGE detected t=32.00s", component=0, statistic=0.02, threshold=0.0046)
    msgs = codec.decode(messages.encode_alert(codec, alert))
    assert [x.get_type() for x in msgs] == ["STATUSTEXT", "FTC_ALERT"]
    got = messages.decode_alert(msgs)
    assert got.text == alert.text and got.source == alert.source
    assert (got.time_usec, got.onset_usec, got.alert_id, got.severity, got.kind, got.state) == \
           (alert.time_usec, alert.onset_usec, alert.alert_id, alert.severity, alert.kind, alert.state)
    assert got.statistic == pytest.approx(0.02) and got.threshold == pytest.approx(0.0046)


def test_bookkeeping_messages_round_trip(codec):
    m = codec.messages
    ack = SampleAck(1_000_000, 51, 2)
    assert messages.decode_sample_ack(codec.decode(messages.encode_sample_ack(codec, ack))) == ack
    status = RunStatus(3_000_000, 20_000, 4500, 3, m.FTC_RUN_STATE_FINISHED, m.FTC_CLOCK_MODE_LOCKSTEP)
    assert messages.decode_run_status(codec.decode(messages.encode_run_status(codec, status))) == status
    hb = codec.decode(messages.encode_heartbeat(codec, m.MAV_STATE_ACTIVE))
    assert hb[0].get_type() == "HEARTBEAT" and hb[0].system_status == m.MAV_STATE_ACTIVE
    cmd = Command(m.FTC_CMD_SET_DAMAGE, (1.0,) + (0.0,) * 6)
    assert messages.decode_command(codec.decode(messages.encode_command(codec, 1, cmd))) == cmd
    ackmsg = codec.decode(messages.encode_command_ack(codec, m.FTC_CMD_SET_DAMAGE, 0, 255))[0]
    assert ackmsg.command == m.FTC_CMD_SET_DAMAGE and ackmsg.result == 0


def _good_frame(codec):
    return messages.encode_actuators(codec, ActuatorCommand(0, 1.0, 0.0, 2.0), True)


def test_malformed_corpus_is_rejected_and_counted(codec):
    good = _good_frame(codec)
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    unknown = bytearray(good)
    unknown[7:10] = (60_000).to_bytes(3, "little")
    wrong_sys = Codec(9, 1).encode(Codec(9, 1).messages.MAVLink_heartbeat_message(1, 8, 0, 0, 4, 3))
    nan_frame = codec.encode(codec.messages.MAVLink_hil_actuator_controls_message(
        0, [math.nan] + [0.0] * 15, 0, 0))
    corpus = {
        "truncated": [good[:5], good[:-3]],
        "bad_crc": [bytes(bad_crc)],
        "bad_magic": [b"\xfe" + good[1:], b"hello world", struct.pack("<d", 1.5)],
        "unknown_id": [bytes(unknown)],
        "wrong_system_id": [wrong_sys],
        "non_finite": [nan_frame],
    }
    for kind, payloads in corpus.items():
        before = codec.rejections[kind]
        for payload in payloads:
            assert codec.decode(payload) == []
        assert codec.rejections[kind] == before + len(payloads), kind
    # good frames after bad ones still decode (no parser state carried across payloads)
    assert len(codec.decode(good)) == 1
    assert codec.decode(b"") == []


def test_random_garbage_never_raises(codec):
    rng = np.random.default_rng(3)
    good = _good_frame(codec)
    for _ in range(2000):
        n = int(rng.integers(0, 80))
        payload = bytes(rng.integers(0, 256, n, dtype=np.uint8))
        if rng.random() < 0.5:                       # mostly-valid frames with one flipped byte
            payload = bytearray(good)
            payload[int(rng.integers(0, len(payload)))] ^= int(rng.integers(1, 256))
            payload = bytes(payload)
        codec.decode(payload)                        # must not raise
    assert sum(codec.rejections.values()) > 0


# --- the fast frame paths (ftc_bus.frames, ftc_bus.state_bundle) against pymavlink itself
# ---------------------------------
def _pymavlink(codec):
    """A bare pymavlink endpoint of the same dialect and ids: the reference."""
    mav = codec.mav_module.MAVLink(None, srcSystem=1, srcComponent=messages.COMP_PLANT)
    mav.robust_parsing = True
    return mav


def _frames(payload: bytes) -> list[bytes]:
    out, pos = [], 0
    while pos < len(payload):
        end = pos + 12 + payload[pos + 1]
        out.append(payload[pos:end])
        pos = end
    return out


def _states(count: int):
    rng = np.random.default_rng(11)
    for k in range(count):
        v = rng.normal(size=21) * [200, 20, 20, 1, 1, 1, 1, 0.5, 3, 1e4, 1e4, 1e3, 200, 1e3, 20, 20, 30, 1, 1, 0.3, 0.1]
        yield PlantState(time_usec=int(k * 20_000), u_b_ftps=v[0], v_b_ftps=v[1], w_b_ftps=v[2], p_radps=v[3],
                         q_radps=v[4], r_radps=v[5], phi_rad=v[6], theta_rad=v[7], psi_rad=v[8], north_ft=v[9],
                         east_ft=v[10], down_ft=v[11], airspeed_ftps=abs(v[12]), altitude_ft=abs(v[13]),
                         alpha_rad=v[19], beta_rad=v[20],
                         elevator_deg=v[14], aileron_deg=v[15], rudder_deg=v[16], throttle_frac=abs(v[17]) % 1,
                         servo_deg=tuple(rng.normal(size=len(messages.MONITORED_SERVOS)) * 10),
                         truth=tuple(rng.normal(size=6)) if k % 2 else ())


def test_state_frames_are_pymavlinks_bytes_both_ways(codec):
    """200 random states: each frame encode_state packs decodes in pymavlink to a message that
    pymavlink packs back to the same bytes (CRC included); each decodes through the codec's fast
    path to the very fields, header and buffers of pymavlink's own decode."""
    mav = _pymavlink(codec)
    for state in _states(200):
        for frame in _frames(messages.encode_state(codec, state)):
            assert bytes(mav.decode(bytearray(frame)).pack(mav)) == frame
            reference = mav.decode(bytearray(frame))
            assert codec.wire_format(type(reference)).decode(frame) is not None       # the fast path took it
            ours = codec.decode(frame)[0]
            assert ours.to_dict() == reference.to_dict() or _same_with_nan(ours.to_dict(), reference.to_dict())
            assert (ours.get_srcSystem(), ours.get_srcComponent(), ours.get_seq(), ours.get_crc()) == \
                   (reference.get_srcSystem(), reference.get_srcComponent(), reference.get_seq(), reference.get_crc())
            assert ours.get_msgbuf() == reference.get_msgbuf() and ours.get_payload() == reference.get_payload()


def test_command_and_status_frames_are_pymavlinks_bytes_both_ways(codec):
    """The FCC's command (HIL_ACTUATOR_CONTROLS) and status, the detector's residuals
    (DEBUG_FLOAT_ARRAY): packed straight from their values, byte for byte pymavlink's."""
    mav = _pymavlink(codec)
    rng = np.random.default_rng(5)
    for k in range(50):
        cmd = ActuatorCommand(k * 20_000, *(rng.normal(size=4) * [10, 10, 10, 0.3]))
        status = {f: float(v) for f, v in zip(FCC_STATUS.fields, rng.normal(size=len(FCC_STATUS.fields)))}
        for payload in (messages.encode_actuators(codec, cmd, k % 2 == 0), FCC_STATUS.encode(codec, k, status),
                        DETECTOR_RESIDUALS.encode(codec, k, {"decision": 1.0})):
            (frame,) = _frames(payload)
            reference = mav.decode(bytearray(frame))
            assert bytes(reference.pack(mav)) == frame
            assert codec.decode(frame)[0].to_dict() == reference.to_dict()


def _same_with_nan(a, b) -> bool:
    """Equal dicts where NaN equals NaN (the covariances' "unknown")."""
    def same(x, y):
        if isinstance(x, list):
            return len(x) == len(y) and all(map(same, x, y))
        return x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y))
    return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)


def test_fast_decode_of_every_stack_message_equals_pymavlinks(codec):
    """Frames pymavlink packs (alerts with strings, commands, bookkeeping) decode alike on both paths."""
    mav = _pymavlink(codec)
    m = codec.messages
    sent = [m.MAVLink_statustext_message(4, b"DAMAGE onset 30.0 s"),
            m.MAVLink_command_long_message(1, 1, 400, 0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0),
            m.MAVLink_named_value_float_message(1234, b"FTC_GAMMA", 0.5),
            m.MAVLink_heartbeat_message(1, 8, 0, 0, 4, 3)]
    for msg in sent:
        frame = bytes(msg.pack(mav))
        reference = mav.decode(bytearray(frame))
        ours = codec.decode(frame)[0]
        assert ours.to_dict() == reference.to_dict() and ours.get_msgbuf() == reference.get_msgbuf()


def test_fast_path_leaves_bad_frames_to_the_usual_rejections(codec):
    frame = bytearray(messages.encode_state(codec, STATE)[:60])        # inside the first frame
    good = bytes(_frames(messages.encode_state(codec, STATE))[0])
    corrupt = bytearray(good)
    corrupt[20] ^= 0xFF
    assert codec.decode(bytes(corrupt)) == [] and codec.rejections["bad_crc"] == 1
    assert codec.decode(bytes(frame)) == [] and codec.rejections["truncated"] == 1
    nan_state = codec.decode(messages.encode_state(codec, replace(STATE, q_radps=math.nan)))
    assert all(msg.get_type() != "ODOMETRY" for msg in nan_state) and codec.rejections["non_finite"] >= 1


def test_a_signed_link_refuses_to_fast_pack_a_command():
    signed = Codec(255, 190, signing_key=bytes(32))
    with pytest.raises(ValueError, match="signed"):
        signed.frame(signed.messages.MAVLink_command_long_message, target_system=1, target_component=1, command=400,
                     confirmation=0, param1=0, param2=0, param3=0, param4=0, param5=0, param6=0, param7=0)


# --- the compiled state bundle (ftc_bus.state_bundle) against pymavlink's own packing --------------
def _reference_bundle(module, mav, state: PlantState) -> bytes:
    """The state bundle as pymavlink (`module`, the dialect; `mav`, its endpoint) packs it from
    messages.py's table, in plain Python: the oracle of state_bundle.encode, field for field."""
    ft = messages.FT_TO_M

    def rotation(phi, theta, psi):
        cr, sr, cp, sp, cy, sy = (math.cos(phi / 2), math.sin(phi / 2), math.cos(theta / 2), math.sin(theta / 2),
                                  math.cos(psi / 2), math.sin(psi / 2))
        return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                cr * cp * sy - sr * sp * cy]

    s = state
    q = rotation(s.phi_rad, s.theta_rad, s.psi_rad)
    cph, sph, cth, sth, cps, sps = (math.cos(s.phi_rad), math.sin(s.phi_rad), math.cos(s.theta_rad),
                                    math.sin(s.theta_rad), math.cos(s.psi_rad), math.sin(s.psi_rad))
    u, v, w = s.u_b_ftps, s.v_b_ftps, s.w_b_ftps
    ned = [((cth * cps) * u + (sph * sth * cps - cph * sps) * v + (cph * sth * cps + sph * sps) * w) * ft,
           ((cth * sps) * u + (sph * sth * sps + cph * cps) * v + (cph * sth * sps - sph * cps) * w) * ft,
           (-sth * u + (sph * cth) * v + (cph * cth) * w) * ft]
    lat = messages.ORIGIN_LAT_DEG + s.north_ft * ft / messages._M_PER_DEG_LAT
    lon = messages.ORIGIN_LON_DEG + s.east_ft * ft / (messages._M_PER_DEG_LAT
                                                      * math.cos(math.radians(messages.ORIGIN_LAT_DEG)))
    cms = [int(min(max(x * 100.0, -32767.0), 32767.0)) for x in ned]
    airspeed = int(min(max(s.airspeed_ftps * ft * 100.0, 0.0), 65535.0))
    covariance = [math.nan] + [0.0] * 20
    active = 0b1111 | (0b1111_1111_0000 if s.servo_deg else 0)
    actuator = [s.elevator_deg, s.aileron_deg, s.rudder_deg, s.throttle_frac, *s.servo_deg]
    sent = [module.MAVLink_odometry_message(s.time_usec, module.MAV_FRAME_LOCAL_NED, module.MAV_FRAME_BODY_FRD,
                                            s.north_ft * ft, s.east_ft * ft, s.down_ft * ft, q, u * ft, v * ft, w * ft,
                                            s.p_radps, s.q_radps, s.r_radps, covariance, covariance, 0,
                                            module.MAV_ESTIMATOR_TYPE_NAIVE, 100),
            module.MAVLink_hil_state_quaternion_message(s.time_usec, q, s.p_radps, s.q_radps, s.r_radps,
                                                        int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                        int(round(s.altitude_ft * ft * 1000.0)), *cms, airspeed,
                                                        airspeed, 0, 0, 0),
            module.MAVLink_actuator_output_status_message(s.time_usec, active, actuator + [0.0] * (32 - len(actuator))),
            module.MAVLink_aoa_ssa_message(s.time_usec, math.degrees(s.alpha_rad), math.degrees(s.beta_rad))]
    if s.truth:
        phi, theta, psi, p, q_rate, r = s.truth
        sent.append(module.MAVLink_sim_state_message(*rotation(phi, theta, psi), phi, theta, psi, 0.0, 0.0, 0.0, p,
                                                     q_rate, r, lat, lon, s.altitude_ft * ft, 0.0, 0.0, *ned))
    frames = []
    for msg in sent:
        mav.seq = 0                 # the bundle's frames share one sequence number
        frames.append(bytes(msg.pack(mav)))
    return b"".join(frames)


def test_the_compiled_bundle_is_pymavlinks_bytes_and_decodes_as_pymavlink_does(codec):
    """300 random states, with and without servos and truth: encode_state's bytes are pymavlink's
    for the messages the table maps the state to; decode_state_payload's PlantState is
    decode_state of pymavlink's own decode of them, field for field (float32 and integer rounding
    included), with the frames counted."""
    mav = _pymavlink(codec)
    consumer = Codec(2, messages.COMP_FCC, accept_system_ids={1})
    for k, state in enumerate(_states(300)):
        state = replace(state, servo_deg=state.servo_deg if k % 3 else ())
        payload = messages.encode_state(codec, state)
        assert payload == _reference_bundle(codec.mav_module, mav, state)
        before = consumer.frames_accepted
        decoded = messages.decode_state_payload(consumer, payload)
        assert decoded == messages.decode_state([mav.decode(bytearray(f)) for f in _frames(payload)])
        assert consumer.frames_accepted - before == len(_frames(payload))
    assert not consumer.rejections


def test_a_state_the_wire_cannot_carry_is_refused_with_the_reason(codec):
    for bad in (replace(STATE, north_ft=math.nan), replace(STATE, north_ft=1e12), replace(STATE, u_b_ftps=math.nan),
                replace(STATE, elevator_deg=1e39), replace(STATE, time_usec=-1), replace(STATE, truth=(0.0,))):
        with pytest.raises(ValueError, match="wire|truth needs"):
            messages.encode_state(codec, bad)
    # a NaN in a float field is carried: the consumer's codec refuses it, counted
    assert messages.encode_state(codec, replace(STATE, p_radps=math.nan))


def test_a_valid_bundle_in_another_order_decodes_alike_through_the_message_objects(codec):
    """The compiled path takes only the plant's own frame order; another order, or a frame too many,
    goes through decode() to the same PlantState."""
    state = replace(STATE, truth=(0.1, 0.2, 0.3, 0.01, 0.02, 0.03))
    frames = _frames(messages.encode_state(codec, state))
    reordered = b"".join([frames[1], frames[0], *frames[2:]])
    expected = messages.decode_state(Codec(2, messages.COMP_FCC).decode(b"".join(frames)))
    consumer = Codec(2, messages.COMP_FCC)
    assert messages.decode_state_payload(consumer, reordered) == expected
    assert consumer.frames_accepted == 5 and not consumer.rejections
    from ftc_bus import state_bundle
    assert state_bundle.decode(consumer, reordered) is None
    assert state_bundle.decode(consumer, b"".join(frames)) == expected
