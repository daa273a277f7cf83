"""The ground station's MAVLink bridge: translation and routing (pure), a GCS's commands answered
through it by the real services, and MAVProxy (from PyPI) run headless against it."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from pymavlink import mavutil

from ftc_bus.codec import Codec
from ftc_bus.messages import PlantState
from ftc_stack import scenario as scenario_mod
from ftc_stack.launcher import Stack, free_loopback_port
from ground_station.mavlink_bridge import GcsRouter, GcsTranslator, MavlinkBridge

SC = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO)
GCS_SYSTEM = 255


def state(t_s: float) -> PlantState:
    return PlantState(time_usec=int(t_s * 1e6), u_b_ftps=150.0, v_b_ftps=0.0, w_b_ftps=5.0, p_radps=0.01,
                      q_radps=0.0, r_radps=0.0, phi_rad=0.1, theta_rad=0.05, psi_rad=-0.2, north_ft=1000.0,
                      east_ft=-50.0, down_ft=-800.0, airspeed_ftps=151.0, altitude_ft=800.0, throttle_frac=0.4)


def test_telemetry_is_decimated_to_its_rate_and_converted_to_gcs_units():
    tr = GcsTranslator(1, telemetry_hz=10.0)
    sent = [tr.telemetry(state(k * 0.02)) for k in range(50)]          # 1 s at 50 Hz
    assert sum(1 for msgs in sent if msgs) == 10
    attitude, position, hud = sent[0]
    assert (attitude.roll, attitude.pitch, attitude.yaw) == pytest.approx((0.1, 0.05, -0.2))
    assert position.relative_alt == round(800 * 0.3048 * 1000) and position.hdg == round((360 - 11.459156) * 100)
    assert hud.airspeed == pytest.approx(151 * 0.3048) and hud.throttle == 40
    with pytest.raises(ValueError, match="rate"):
        GcsTranslator(1, telemetry_hz=0.0)


class _QuietBus:
    def subscribe(self, *args, **kwargs):
        pass


def test_the_bridge_listens_only_on_the_interface_it_is_given():
    """Localhost unless told otherwise; an interface this machine does not have is refused, not
    replaced by another (no silent 0.0.0.0)."""
    for bind, expected in ((None, "127.0.0.1"), ("127.0.0.1", "127.0.0.1"), ("0.0.0.0", "0.0.0.0")):
        bridge = MavlinkBridge(_QuietBus(), [1]) if bind is None else MavlinkBridge(_QuietBus(), [1], bind_host=bind)
        try:
            assert bridge.sock.getsockname()[0] == expected
        finally:
            bridge.close()
    with pytest.raises(OSError):
        MavlinkBridge(_QuietBus(), [1], bind_host="203.0.113.1")        # TEST-NET-3: not an interface here


def test_gcs_messages_are_routed_to_the_vehicle_and_service_that_answer_them_or_counted():
    tr = GcsRouter([1, 2])
    gcs = Codec(GCS_SYSTEM, 190)
    m = gcs.messages
    datagram = gcs.encode(m.MAVLink_param_request_list_message(1, 1),
                          m.MAVLink_command_long_message(1, 1, m.MAV_CMD_INJECT_FAILURE, 0, 1, 0, 1, 0, 0, 0, 0),
                          m.MAVLink_param_set_message(7, 1, b"FTC_ADAPT", 0.0, m.MAV_PARAM_TYPE_REAL32),
                          m.MAVLink_heartbeat_message(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3),
                          m.MAVLink_mission_request_list_message(1, 1, 0))
    routed = [(vid, target, msg.get_type()) for vid, target, msg in tr.inbound(datagram)]
    assert routed == [(1, "fcc", "PARAM_REQUEST_LIST"), (1, "plant", "COMMAND_LONG")]
    broadcast = gcs.encode(m.MAVLink_param_request_list_message(0, 0))
    assert [(vid, target) for vid, target, _ in tr.inbound(broadcast)] == [(1, "fcc"), (2, "fcc")]
    assert tr.ignored == Counter({"other_system": 1, "gcs_own": 1, "unsupported:MISSION_REQUEST_LIST": 1})
    nan_set = gcs.encode(m.MAVLink_param_set_message(1, 1, b"FTC_ADAPT", float("nan"), m.MAV_PARAM_TYPE_REAL32))
    assert tr.inbound(b"\x00garbage") == [] and tr.inbound(nan_set) == []
    assert tr.codec.rejections["bad_magic"] == 1 and tr.codec.rejections["non_finite"] == 1


def gcs_round_trip(sock: socket.socket, gcs: Codec, bridge_addr, outgoing, wanted, timeout_s=20.0) -> list:
    """Send `outgoing` to the bridge, collect decoded messages until `wanted(messages)` holds."""
    got = []
    sock.sendto(outgoing, bridge_addr)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not wanted(got):
        try:
            data, _ = sock.recvfrom(65535)
        except socket.timeout:
            continue
        got += gcs.decode(data)
    return got


@pytest.mark.slow
def test_a_gcs_reads_and_sets_parameters_and_injects_a_fault_through_the_bridge(tmp_path):
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    gcs = Codec(GCS_SYSTEM, 190, accept_system_ids={SC.vehicle_id})
    m = gcs.messages
    stack = Stack(str(scenario_mod.DEFAULT_SCENARIO), tmp_path / "run", echo_alerts=False,
                  ground_args=("--mavlink-bridge", f"127.0.0.1:{sock.getsockname()[1]}"))
    try:
        stack.start()
        bridge_addr = None
        deadline = time.monotonic() + 60
        while bridge_addr is None and time.monotonic() < deadline:      # the bridge's first heartbeat
            try:
                data, addr = sock.recvfrom(65535)
            except socket.timeout:
                continue
            if any(msg.get_type() == "HEARTBEAT" for msg in gcs.decode(data)):
                bridge_addr = addr
        assert bridge_addr is not None, "no HEARTBEAT from the bridge"
        assert bridge_addr[0] == "127.0.0.1"                   # it listens on localhost only, by default
        values = gcs_round_trip(sock, gcs, bridge_addr, gcs.encode(m.MAVLink_param_request_list_message(1, 0)),
                                lambda got: sum(g.get_type() == "PARAM_VALUE" for g in got) >= 7)
        names = {g.param_id for g in values if g.get_type() == "PARAM_VALUE"}
        assert {"FTC_ADAPT", "FTC_GAMMA_SCL", "FTC_REF_SRC"} <= names
        refused = gcs_round_trip(sock, gcs, bridge_addr, gcs.encode(
            m.MAVLink_param_set_message(1, 0, b"FTC_GAMMA_SCL", 50.0, m.MAV_PARAM_TYPE_REAL32)),
            lambda got: any(g.get_type() == "PARAM_VALUE" and g.param_id == "FTC_GAMMA_SCL" for g in got))
        [answer] = [g for g in refused if g.get_type() == "PARAM_VALUE" and g.param_id == "FTC_GAMMA_SCL"]
        assert answer.param_value <= 1.0                                 # out of range: the value in effect
        acks = gcs_round_trip(sock, gcs, bridge_addr, gcs.encode(
            m.MAVLink_command_long_message(1, 0, 31999, 0, 0, 0, 0, 0, 0, 0, 0)),
            lambda got: any(g.get_type() == "COMMAND_ACK" for g in got))
        [ack] = [g for g in acks if g.get_type() == "COMMAND_ACK"]
        assert (ack.command, ack.result) == (31999, m.MAV_RESULT_UNSUPPORTED)
        assert stack.wait(timeout_s=240) == {"plant": 0, "fcc": 0, "detector": 0, "ground": 0}
    finally:
        stack.stop()
        sock.close()
    log = (tmp_path / "run" / "ground.log").read_text()
    assert "forwarded {'PARAM_REQUEST_LIST': 1, 'PARAM_SET': 1, 'COMMAND_LONG': 1}" in log


@pytest.mark.slow
def test_mavproxy_receives_heartbeat_attitude_and_the_damage_statustext(tmp_path):
    port = free_loopback_port()
    mavproxy = Path(sys.executable).parent / "mavproxy.py"
    assert mavproxy.exists(), "MAVProxy is missing: run scripts/setup.sh"
    tlog = tmp_path / "flight.tlog"
    proc = subprocess.Popen([str(mavproxy), f"--master=udpin:127.0.0.1:{port}", "--daemon", "--non-interactive",
                             "--default-modules=link,log", f"--state-basedir={tmp_path}", f"--logfile={tlog}"],
                            stdout=open(tmp_path / "mavproxy.out", "w"), stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL)
    stack = Stack(str(scenario_mod.DEFAULT_SCENARIO), tmp_path / "run", echo_alerts=False,
                  ground_args=("--mavlink-bridge", f"127.0.0.1:{port}"))
    try:
        time.sleep(2.0)                                                  # MAVProxy listening
        stack.start()
        assert stack.wait(timeout_s=240) == {"plant": 0, "fcc": 0, "detector": 0, "ground": 0}
        time.sleep(1.0)
    finally:
        stack.stop()
        proc.terminate()
        proc.wait(timeout=20)
    seen, texts = Counter(), []
    log = mavutil.mavlink_connection(str(tlog))
    while (msg := log.recv_match()) is not None:
        if msg.get_srcSystem() == SC.vehicle_id:
            seen[msg.get_type()] += 1
            if msg.get_type() == "STATUSTEXT":
                texts.append((msg.severity, msg.text))
    assert seen["HEARTBEAT"] >= 2 and seen["ATTITUDE"] >= SC.duration_s * 5      # ≥ half of 10 Hz
    assert any(sev == 2 and text.startswith("DAMAGE") for sev, text in texts), texts   # MAV_SEVERITY_CRITICAL
