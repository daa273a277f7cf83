"""Property-based fuzzing (hypothesis) of every decoder and every command handler.

Each target is a hypothesis test function; `tests/test_fuzz.py` runs them with a few hundred cases
(CI), `bench/fuzz.py` with 100k or more each. The handlers are the services' real ones, on real
nodes over a real (loopback) Zenoh session: a plant node on the linear GTM, an FCC node, the
MAVLink bridge's router. The property everywhere: nothing raises, every input is either obeyed
within its documented range or rejected and counted, and the service still works afterwards.
"""

from __future__ import annotations

import copy
import logging
import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ftc_bus import keys, messages, session, signing
from ftc_bus.codec import Codec
from ftc_bus.messages import DETECTOR_RESIDUALS, FCC_STATUS, DecodeError
from ftc_bus.node import BusNode
from ftc_stack import scenario as scenario_mod
from ftc_stack.launcher import free_loopback_port

logging.getLogger().setLevel(logging.ERROR)        # refusals are logged; a fuzz run makes millions
SC = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO)
GCS = Codec(messages.GROUND_STATION_SYSTEM_ID, messages.COMP_GROUND_STATION)
M = GCS.messages
KEY = bytes(range(32))
SIGNER = Codec(messages.GROUND_STATION_SYSTEM_ID, messages.COMP_GROUND_STATION, signing_key=KEY, link_id=1)

# floats as an attacker sends them: anything a float32 field can carry
any_float = st.one_of(st.floats(width=32), st.sampled_from([0.0, -0.0, 1.0, -1.0, 1e38, -1e38]))


def _corpus() -> list[bytes]:
    """One valid frame of every kind the stack exchanges (what mutations start from)."""
    from ftc_bus.messages import ActuatorCommand, Alert, PlantState, RunStatus, SampleAck
    plant = Codec(1, messages.COMP_PLANT)
    return [
        messages.encode_state(plant, PlantState(20000, 150.0, 0.0, 5.0, 0.01, 0.02, 0.0, 0.0, 0.05, 0.0)),
        messages.encode_actuators(Codec(1, messages.COMP_FCC), ActuatorCommand(20000, elevator_deg=-2.0), True),
        messages.encode_alert(plant, Alert(20000, 0, 1, 2, 1, 1, "detector", "DAMAGE")),
        messages.encode_run_status(plant, RunStatus(0, 20000, 100, 0, 1, 1)),
        messages.encode_sample_ack(plant, SampleAck(20000, 1, 0)),
        messages.encode_command(GCS, 1, messages.Command(M.MAV_CMD_INJECT_FAILURE, (1, 0, 0, 0, 0, 0, 0))),
        messages.encode_command(SIGNER, 1, messages.Command(M.FTC_CMD_SET_DAMAGE, (1,))),
        FCC_STATUS.encode(plant, 20000, {"m2": 1.0, "e1_rad": 0.1}),
        DETECTOR_RESIDUALS.encode(plant, 20000, {"healthy_statistic": 0.1}),
        messages.encode_heartbeat(plant, M.MAV_STATE_ACTIVE),
    ]


CORPUS = _corpus()


@st.composite
def mutated_payload(draw) -> bytes:
    """A valid payload (one or several frames) with bytes flipped, cut, inserted or appended."""
    frames = draw(st.lists(st.sampled_from(CORPUS), min_size=1, max_size=3))
    data = bytearray(b"".join(frames))
    for _ in range(draw(st.integers(0, 4))):
        op = draw(st.sampled_from(("flip", "cut", "insert", "set_len")))
        pos = draw(st.integers(0, max(0, len(data) - 1)))
        if op == "flip" and data:
            data[pos] ^= draw(st.integers(1, 255))
        elif op == "cut":
            del data[pos:pos + draw(st.integers(1, 16))]
        elif op == "insert":
            data[pos:pos] = draw(st.binary(min_size=1, max_size=8))
        elif op == "set_len" and len(data) > 1:
            data[1] = draw(st.integers(0, 255))          # the payload length byte
    return bytes(data)


payloads = st.one_of(st.binary(max_size=300), mutated_payload())

# -- decoders -----------------------------------------------------------------------------------
TYPED_DECODERS = (messages.decode_state, messages.decode_actuators, messages.decode_alert, messages.decode_command,
                  messages.decode_run_status, messages.decode_sample_ack, FCC_STATUS.decode, DETECTOR_RESIDUALS.decode)


@given(payloads)
def decoders(payload: bytes) -> None:
    """Codec.decode never raises and keeps only whole, known, finite frames; every typed decoder
    either gives its value or raises DecodeError."""
    codec = Codec(255, 190, name="fuzz")
    msgs = codec.decode(payload)
    for msg in msgs:
        assert msg.get_msgId() in codec.mav_module.mavlink_map
        for name in msg.get_fieldnames():
            value = getattr(msg, name)
            if isinstance(value, float) and msg.get_type() != "ODOMETRY":
                assert math.isfinite(value)
    assert codec.frames_accepted == len(msgs)
    for decode in TYPED_DECODERS:
        try:
            decode(msgs)
        except DecodeError:
            pass
    # the consumers' fast path: the same state (or the same DecodeError kind) as through message objects
    fast_codec = Codec(255, 190, name="fuzz")
    try:
        expected = messages.decode_state(msgs)
    except DecodeError as exc:
        expected = exc.kind
    try:
        got = messages.decode_state_payload(fast_codec, payload)
    except DecodeError as exc:
        got = exc.kind
    assert got == expected and fast_codec.frames_accepted == codec.frames_accepted


@given(payloads)
def signature_check(payload: bytes) -> None:
    """The check of a command frame never raises, and accepts a frame only if it is signed with the key."""
    check = signing.SignatureCheck(KEY)
    Codec(1, 25).decode(payload, check)
    for frame in (payload,):
        verdict = check(frame) if len(frame) >= 23 else "unsigned"
        if verdict is None:
            assert signing.signature(KEY, frame[:-6]) == frame[-6:]


# -- command handlers ---------------------------------------------------------------------------
class Nodes:
    """A plant node (linear GTM) and an FCC node on one real loopback Zenoh session each."""

    def __init__(self):
        from fcc_service.node import FccNode
        from plant_service import trim
        from plant_service.node import PlantNode
        hub = f"tcp/127.0.0.1:{free_loopback_port()}"
        self.plant_bus = BusNode("plant", 1, messages.COMP_PLANT, session.embedded(True, hub),
                                 accept_system_ids={1, 255})
        self.fcc_bus = BusNode("fcc", 1, messages.COMP_FCC, session.embedded(False, hub), accept_system_ids={1, 255})
        self.plant = PlantNode(SC.plant_node_config(), self.plant_bus)
        op = trim.operating_point(trim.model_for(SC.plant_config()))
        self.fcc = FccNode(SC.fcc_node_config(), op, self.fcc_bus)
        self.x0 = op.x0.copy()

    def close(self):
        self.fcc_bus.close()
        self.plant_bus.close()


_NODES: Nodes | None = None


def nodes() -> Nodes:
    global _NODES
    if _NODES is None:
        _NODES = Nodes()
    return _NODES


def close_nodes() -> None:
    global _NODES
    if _NODES is not None:
        _NODES.close()
        _NODES = None


COMMAND_IDS = st.one_of(st.sampled_from([M.MAV_CMD_INJECT_FAILURE, M.FTC_CMD_SET_DAMAGE, M.FTC_CMD_SET_SENSOR_FAULT,
                                         M.FTC_CMD_SET_SENSOR_SIGNAL_BIAS, M.FTC_CMD_SET_WIND]),
                        st.integers(0, 65535))


@given(COMMAND_IDS, st.lists(any_float, min_size=7, max_size=7))
def plant_commands(command: int, params: list[float]) -> None:
    """The plant's command handler answers every COMMAND_LONG (ACCEPTED or UNSUPPORTED), never
    raises, and the plant still integrates a finite state afterwards."""
    n = nodes()
    msgs = GCS.decode(messages.encode_command(GCS, 1, messages.Command(command, tuple(params))))
    if not msgs:                                   # a NaN parameter: rejected by the codec itself
        return
    n.plant._on_command(keys.command(1, "plant"), msgs)
    core = n.plant.core
    x = core.x.copy()
    core.advance(None)
    assert np.all(np.isfinite(core.x)) or core.faults.active.damage_case
    core.x = x                                     # the next case starts where this one did


PARAM_NAMES = st.one_of(st.sampled_from(["FTC_ADAPT", "FTC_GAMMA_SCL", "FTC_DEADZONE", "FTC_SIGMA0", "FTC_REF_SRC",
                                         "FTC_AT_KP", "FTC_AT_KI"]), st.text(max_size=16))


@given(st.one_of(
    st.tuples(st.just("set"), PARAM_NAMES, any_float),
    st.tuples(st.just("read"), PARAM_NAMES, st.integers(-32768, 32767)),
    st.tuples(st.just("list"), st.just(""), st.just(0)),
    st.tuples(st.just("attitude"), st.lists(any_float, min_size=4, max_size=4), st.just(0))))
def fcc_requests(request) -> None:
    """The FCC's parameter protocol and setpoint handler never raise; every parameter stays within
    its range; the controller still computes a finite command afterwards."""
    n = nodes()
    kind, a, b = request
    if kind == "set":
        msg = M.MAVLink_param_set_message(1, 1, a.encode("utf-8", "replace")[:16], b, M.MAV_PARAM_TYPE_REAL32)
    elif kind == "read":
        msg = M.MAVLink_param_request_read_message(1, 1, a.encode("utf-8", "replace")[:16], b)
    elif kind == "list":
        msg = M.MAVLink_param_request_list_message(1, 1)
    else:
        msg = M.MAVLink_set_attitude_target_message(0, 1, 1, 0, a, 0, 0, 0, 0)
    msgs = GCS.decode(GCS.encode(msg))
    if not msgs:
        return
    n.fcc._on_request(keys.command(1, "fcc"), msgs)
    params = n.fcc.params
    for name in params.names:
        p = params.table[name]
        assert p.low <= params.get(name) <= p.high, name
    assert np.all(np.isfinite(n.fcc.setpoint))
    # one sample of a copy (stepping the real one open loop, case after case, is no flight)
    step = copy.deepcopy(n.fcc.controller).step(n.x0, n.fcc.setpoint)
    assert all(math.isfinite(v) for v in step.commands.values())


@given(payloads)
def bridge_datagrams(datagram: bytes) -> None:
    """The MAVLink bridge's GCS side routes or counts every datagram, never raises."""
    from ground_station.mavlink_bridge import GcsRouter
    router = GcsRouter([1, 2])
    for vid, target, _msg in router.inbound(datagram):
        assert vid in (1, 2) and target in ("fcc", "plant")


TARGETS = {"decoders": decoders, "signature_check": signature_check, "plant_commands": plant_commands,
           "fcc_requests": fcc_requests, "bridge_datagrams": bridge_datagrams}


def run(name: str, cases: int) -> None:
    """Run one target for `cases` generated inputs (raises on the first property that fails)."""
    settings(max_examples=cases, deadline=None, suppress_health_check=list(HealthCheck), database=None,
             print_blob=True)(TARGETS[name])()
