"""MAVLink 2 signing of commands: the check itself (pure), and every rejection case over the bus with
the SECURITY alert it raises (real processes, real Zenoh, real signed frames)."""

import json
import threading
import time

import pytest

from ftc_bus import keys, messages, session, signing
from ftc_bus.codec import Codec
from ftc_stack.launcher import Stack
from tests.conftest import scenario_text

KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))


def command_frame(codec, command=None) -> bytes:
    m = codec.messages
    return messages.encode_command(codec, 1, messages.Command(command or m.FTC_CMD_SET_DAMAGE))   # case 0: none


def stale_frame(key: bytes, age_s: float) -> bytes:
    """A correctly signed command whose timestamp is age_s old, on a stream never seen (link 9)."""
    codec = Codec(messages.GROUND_STATION_SYSTEM_ID, messages.COMP_GROUND_STATION)
    mav = codec.mav_module.MAVLink(None, srcSystem=255, srcComponent=190)
    mav.signing.secret_key, mav.signing.link_id, mav.signing.sign_outgoing = key, 9, True
    mav.signing.timestamp = signing.now_ticks(time.time() - age_s)
    m = codec.messages
    return bytes(m.MAVLink_command_long_message(1, 0, m.FTC_CMD_SET_WIND, 0, 0, 0, 0, 0, 0, 0, 0).pack(mav))


def test_key_files(tmp_path):
    path = signing.write_key(tmp_path / "key")
    assert len(signing.load_key(path)) == 32 and (path.stat().st_mode & 0o777) == 0o600
    with pytest.raises(FileExistsError):
        signing.write_key(path)
    (tmp_path / "short").write_text("abcd\n")
    with pytest.raises(signing.SigningKeyError, match="64 hexadecimal"):
        signing.load_key(tmp_path / "short")
    with pytest.raises(signing.SigningKeyError, match="cannot read"):
        signing.load_key(tmp_path / "missing")


def test_the_check_accepts_signed_frames_and_names_each_rejection():
    signer = Codec(255, 190, signing_key=KEY, link_id=190)
    check = signing.SignatureCheck(KEY)
    first, second = command_frame(signer), command_frame(signer)
    assert first[2] & signing.INCOMPAT_SIGNED and check(first) is None and check(second) is None
    assert check(first) == "replayed"                                   # the same frame again
    assert check(command_frame(Codec(255, 190))) == "unsigned"
    assert check(command_frame(Codec(255, 190, signing_key=OTHER_KEY, link_id=190))) == "bad_signature"
    tampered = bytearray(command_frame(signer))
    tampered[12] ^= 0x01                                                # a payload byte changed
    assert check(bytes(tampered)) == "bad_signature"
    assert check(stale_frame(KEY, 120.0)) == "stale_timestamp"
    assert check(stale_frame(KEY, 10.0)) is None                        # within the minute the spec allows
    # a forged frame with a far-future timestamp must not lock the stream out
    forged = bytearray(command_frame(signer))
    forged[-12:-6] = (2 ** 47).to_bytes(6, "little")
    assert check(bytes(forged)) == "bad_signature" and check(command_frame(signer)) is None


def test_only_commands_are_signed_and_signed_frames_decode_everywhere():
    signer = Codec(255, 190, signing_key=KEY, link_id=190)
    m = signer.messages
    heartbeat = messages.encode_heartbeat(signer, m.MAV_STATE_ACTIVE)
    assert not heartbeat[2] & signing.INCOMPAT_SIGNED
    plain = Codec(1, 25)
    (msg,) = plain.decode(command_frame(signer))                        # a receiver without a key: as usual
    assert msg.get_type() == "COMMAND_LONG"
    check = signing.SignatureCheck(KEY)
    assert plain.decode(command_frame(Codec(255, 190)), check) == []
    assert plain.rejections["command_unsigned"] == 1


class Sender:
    """A ground-station-side session that sends raw frames and collects command acks and PARAM_VALUEs."""

    def __init__(self, hub: str):
        self.session = session.open_session(session.embedded(is_hub=False, hub=hub))
        self.codec = Codec(255, 190)
        self.acks, self.params, self.t = [], [], 0.0
        self.lock = threading.Lock()
        self.subs = [self.session.declare_subscriber(keys.command_ack(1, "plant"), self._on_ack),
                     self.session.declare_subscriber(keys.fcc_params(1), self._on_param),
                     self.session.declare_subscriber(keys.state(1), self._on_state)]

    def _on_ack(self, sample):
        with self.lock:
            self.acks += [a.result for a in self.codec.decode(sample.payload.to_bytes())]

    def _on_param(self, sample):
        with self.lock:
            self.params += [(messages.char_field(p.param_id), p.param_value)
                            for p in self.codec.decode(sample.payload.to_bytes())]

    def _on_state(self, sample):
        self.t = messages.decode_state(self.codec.decode(sample.payload.to_bytes())).time_usec / 1e6

    def put(self, target: str, frame: bytes):
        self.session.put(keys.command(1, target), frame)

    def settle(self, seconds=0.5):
        time.sleep(seconds)
        with self.lock:
            return list(self.acks), list(self.params)

    def close(self):
        for s in self.subs:
            s.undeclare()
        self.session.close()


@pytest.mark.slow
def test_unsigned_wrongly_signed_and_replayed_commands_are_rejected_and_alerted(tmp_path):
    key_file = tmp_path / "signing.key"
    key_file.write_text(KEY.hex() + "\n")
    path = tmp_path / "secure.toml"
    path.write_text(scenario_text(duration_s=600.0))
    stack = Stack(str(path), tmp_path / "run", signing_key=str(key_file))
    sender = None
    try:
        stack.start()
        sender = Sender(stack.hub)
        deadline = time.monotonic() + 60
        while sender.t < 1.0:
            assert time.monotonic() < deadline, "no flight"
            time.sleep(0.05)
        good = Codec(255, 190, signing_key=KEY, link_id=3)
        m = good.messages
        signed = command_frame(good)
        sender.put("plant", signed)
        acks, _ = sender.settle()
        assert acks == [m.MAV_RESULT_ACCEPTED]                          # a signed command is obeyed
        sender.put("plant", signed)                                     # replayed
        sender.put("plant", command_frame(Codec(255, 190)))             # unsigned
        sender.put("plant", command_frame(Codec(255, 190, signing_key=OTHER_KEY, link_id=3)))   # wrong key
        sender.put("plant", stale_frame(KEY, 120.0))                    # a recording from two minutes ago
        param_set = m.MAVLink_param_set_message(1, 1, b"FTC_DEADZONE", 0.5, m.MAV_PARAM_TYPE_REAL32)
        sender.put("fcc", Codec(255, 190).encode(param_set))            # unsigned parameter change
        acks, params = sender.settle(1.0)
        assert acks == [m.MAV_RESULT_ACCEPTED] and params == []         # none of them was obeyed
        sender.put("fcc", good.encode(param_set))
        _, params = sender.settle(1.0)
        assert params == [("FTC_DEADZONE", 0.5)]                        # the signed one is
        stack.stop()
    finally:
        if sender is not None:
            sender.close()
        stack.stop()
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    security = [(a["source"], messages.component_name("SECURITY", a["component"]), a["text"])
                for a in summary["alerts"] if a["kind"] == m.FTC_FAULT_KIND_SECURITY]
    assert sorted(security) == [
        ("fcc", "unsigned", "SECURITY: 1 unsigned command rejected"),
        ("plant", "bad_signature", "SECURITY: 1 bad signature command rejected"),
        ("plant", "replayed", "SECURITY: 1 replayed command rejected"),
        ("plant", "stale_timestamp", "SECURITY: 1 stale timestamp command rejected"),
        ("plant", "unsigned", "SECURITY: 1 unsigned command rejected")]
    assert all(a["severity"] == m.MAV_SEVERITY_ALERT for a in summary["alerts"] if a["kind"] == 8)
    plant_log = (tmp_path / "run" / "plant.log").read_text()
    assert "command_replayed" in plant_log and "Traceback" not in plant_log
