"""Multi-host for real: the router and each service in its own Linux network namespace (own address,
a veth pair to a bridge in the router's namespace), over the shipped compose configs (mutual TLS,
access control) and the signing key. The flight must equal the single-host one sample for sample
(lockstep); a cut link (the FCC's veth down, then up) must be recovered from, the gap reported.

The router is a Zenoh session in router mode (`ftc router`): no zenohd in the registries here."""

import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from ftc_bus import keys, messages, session
from ftc_bus.codec import Codec
from ftc_stack.launcher import Stack
from tests.conftest import scenario_text
from tests.test_compose import COMPOSE, local_config

pytestmark = pytest.mark.slow      # every test here flies for tens of seconds (scripts/test.sh prints the durations)

SUBNET = "10.77.0"
ROUTER_IP = f"{SUBNET}.1"
HOSTS = {"plant": 11, "fcc": 12, "detector": 13, "ground": 14}
IDENTITY = {"plant": "plant", "fcc": "fcc", "detector": "detector", "ground": "ground_station"}
PORT = 7447
DURATION_S = 40.0


def sh(*cmd: str) -> None:
    subprocess.run(cmd, check=True, capture_output=True)


class Network:
    """ns ftc-r holds the bridge and the router (10.77.0.1); each service gets ns ftc-<name>, the
    test process itself reaches the bridge from the root namespace as 10.77.0.100."""

    def __init__(self):
        self.namespaces = ["ftc-r", *(f"ftc-{n}" for n in HOSTS)]
        try:
            sh("ip", "netns", "add", "ftc-r")
        except (subprocess.CalledProcessError, FileNotFoundError) as exc:
            pytest.skip(f"network namespaces not permitted here ({exc}): the multi-host test needs "
                        "root or CAP_NET_ADMIN and iproute2")
        try:
            self._build()
        except Exception:
            self.remove()
            raise

    def _build(self) -> None:
        r = ("ip", "netns", "exec", "ftc-r")
        sh(*r, "ip", "link", "add", "br0", "type", "bridge")
        sh(*r, "ip", "addr", "add", f"{ROUTER_IP}/24", "dev", "br0")
        sh(*r, "ip", "link", "set", "br0", "up")
        sh(*r, "ip", "link", "set", "lo", "up")
        for name, host in {**HOSTS, "test": 100}.items():
            ns = None if name == "test" else f"ftc-{name}"
            if ns:
                sh("ip", "netns", "add", ns)
            inner, outer = f"ftc{host}", f"br{host}"
            sh("ip", "link", "add", inner, "type", "veth", "peer", "name", outer)
            sh("ip", "link", "set", outer, "netns", "ftc-r")
            sh(*r, "ip", "link", "set", outer, "master", "br0")
            sh(*r, "ip", "link", "set", outer, "up")
            inside = ("ip", "netns", "exec", ns) if ns else ()
            if ns:
                sh("ip", "link", "set", inner, "netns", ns)
                sh(*inside, "ip", "link", "set", "lo", "up")
            sh(*inside, "ip", "addr", "add", f"{SUBNET}.{host}/24", "dev", inner)
            sh(*inside, "ip", "link", "set", inner, "up")

    def wrap(self, name: str) -> list[str]:
        return ["ip", "netns", "exec", f"ftc-{name}"]

    def set_link(self, name: str, up: bool) -> None:
        """The service's cable: its veth end at the bridge, down or up."""
        sh("ip", "netns", "exec", "ftc-r", "ip", "link", "set", f"br{HOSTS[name]}", "up" if up else "down")

    def remove(self) -> None:
        subprocess.run(["ip", "link", "del", "ftc100"], capture_output=True)
        for ns in self.namespaces:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


@pytest.fixture(scope="module")
def net(tmp_path_factory):
    network = Network()
    tmp = tmp_path_factory.mktemp("multihost")
    pki = tmp / "pki"
    sh(str(COMPOSE / "make-certs.sh"), str(pki), ROUTER_IP)
    (pki / "signing.key").write_text(bytes(range(32)).hex() + "\n")
    configs = {}
    for name in ("router", *IDENTITY.values(), "campaign"):
        path = Path(local_config(pki, name, tmp, PORT))
        path.write_text(path.read_text().replace(f"tls/localhost:{PORT}", f"tls/{ROUTER_IP}:{PORT}")
                        .replace(f"tls/127.0.0.1:{PORT}", f"tls/{ROUTER_IP}:{PORT}"))
        configs[name] = str(path)
    router = subprocess.Popen(["ip", "netns", "exec", "ftc-r", sys.executable, "-m", "ftc_stack.cli", "router",
                               "--config", configs["router"]], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True)
    try:
        assert "serving" in router.stdout.readline()
        yield network, configs, pki / "signing.key", tmp
    finally:
        router.terminate()
        router.wait(timeout=10)
        network.remove()


def fly(scenario: Path, out: Path, net=None, during=None):
    if net is None:
        stack = Stack(str(scenario), out)
    else:
        network, configs, key, _ = net
        stack = Stack(str(scenario), out, bus_config={s: configs[i] for s, i in IDENTITY.items()},
                      wrap={s: network.wrap(s) for s in HOSTS}, signing_key=str(key))
    try:
        stack.start()
        if during is not None:
            during(stack)
        codes = stack.wait(timeout_s=240)
    finally:
        stack.stop()
    return codes, json.loads((out / "summary.json").read_text()), dict(np.load(out / "telemetry.npz"))


@pytest.fixture(scope="module")
def scenario(net):
    path = net[3] / "flight.toml"
    path.write_text(scenario_text(duration_s=DURATION_S, lockstep__timeout_s=20.0))
    return path


def test_a_flight_across_namespaces_equals_the_single_host_flight(net, scenario, tmp_path):
    codes1, summary1, tm1 = fly(scenario, tmp_path / "single")
    codes2, summary2, tm2 = fly(scenario, tmp_path / "multi", net)
    assert codes1 == codes2 == {"plant": 0, "fcc": 0, "detector": 0, "ground": 0}
    assert summary2["samples_missed"] == 0 and summary2["samples_received"] == summary1["samples_received"]
    assert summary2["alerts"] == summary1["alerts"] and any(a["kind"] == 1 for a in summary2["alerts"])
    assert set(tm1) == set(tm2)
    for name in tm1:                       # the same numbers, to the bit, in lockstep
        np.testing.assert_array_equal(tm2[name], tm1[name], err_msg=name)
    log = (tmp_path / "multi" / "plant.log").read_text()
    assert "Traceback" not in log


def test_a_cut_link_is_recovered_with_the_gap_reported(net, scenario, tmp_path):
    network, configs, _, _ = net
    seen = threading.Event()
    codec = Codec(messages.GROUND_STATION_SYSTEM_ID, messages.COMP_GROUND_STATION)
    watcher = session.open_session(session.load(configs["campaign"]))

    def on_state(sample):
        if messages.decode_state(codec.decode(sample.payload.to_bytes())).time_usec >= 5_000_000:
            seen.set()

    sub = watcher.declare_subscriber(keys.state(1), on_state)

    def cut(stack):
        assert seen.wait(120), "no state at t >= 5 s"
        network.set_link("fcc", False)
        time.sleep(3.0)                    # beyond the 1 s lease: the router drops the FCC
        network.set_link("fcc", True)

    try:
        codes, summary, tm = fly(scenario, tmp_path / "cut", net, during=cut)
    finally:
        sub.undeclare()
        watcher.close()
    assert codes == {"plant": 0, "fcc": 0, "detector": 0, "ground": 0}
    assert summary["run_state"] == "finished" and summary["samples_missed"] == 0   # no record lost
    texts = [a["text"] for a in summary["alerts"]]
    assert "FCC LOST: liveliness token gone" in texts and "FCC BACK: liveliness token up" in texts
    assert any(t.startswith("SAFE HOLD:") for t in texts) and any(t.startswith("SAFE HOLD END") for t in texts)
    stats = json.loads((tmp_path / "cut" / "plant.log").read_text().split("run stats ", 1)[1].splitlines()[0])
    (hold,) = stats["safe_holds"]                                      # the gap, reported
    assert hold["end_s"] > hold["start_s"] >= 5.0 and hold["samples"] > 0
    t = tm["tracking/e_theta_deg/t"]
    assert np.all(np.diff(t) > 0)
    # no FCC through the hold; only a new FCC's answers in the samples before the plant saw its token
    # (they came too late to be used: the plant had flown those samples at trim)
    in_hold = t[(t > hold["start_s"]) & (t < hold["end_s"])]
    assert np.all(in_hold >= hold["end_s"] - 0.1), in_hold
    e = np.abs(tm["tracking/e_theta_deg/v"])
    assert e[t > hold["end_s"] + 5.0].max() < 0.05                    # tracking again after the gap
    assert "re-engaged" in (tmp_path / "cut" / "fcc.log").read_text()
