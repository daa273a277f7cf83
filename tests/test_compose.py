"""compose/: Docker does not run here, so the compose file and the Zenoh configs are checked
structurally (every referenced file exists, commands parse, ports and identities agree), and the
shipped router and client configs are then used for real: mutual TLS and access control on loopback."""

import re
import shlex
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml
import zenoh

from ftc_stack.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
COMPOSE = ROOT / "compose"
SERVICES = {"plant": "plant", "fcc": "fcc", "detector": "detector", "ground": "ground_station"}
CERT_DIR_IN_IMAGE = "/etc/ftc/certs"


def compose() -> dict:
    return yaml.safe_load((COMPOSE / "docker-compose.yml").read_text())


def expand(arg: str) -> str:
    """Compose's ${VAR:-default} interpolation, with every variable unset."""
    return re.sub(r"\$\{[A-Z_]+:-([^}]*)\}", r"\1", arg)


def zenoh_config(name: str) -> dict:
    conf = zenoh.Config.from_file(str(COMPOSE / "zenoh" / f"{name}.json5"))
    import json
    return {key: json.loads(conf.get_json(key)) for key in ("mode", "listen", "connect", "transport", "access_control")}


def in_image(path: str) -> Path:
    """Where a path inside the image comes from in this checkout (the Dockerfile copies the project
    to /app; compose mounts compose/zenoh and compose/certs)."""
    for image, here in (("/app/", ROOT), ("/etc/ftc/zenoh/", COMPOSE / "zenoh")):
        if path.startswith(image):
            return here / path[len(image):]
    raise AssertionError(f"{path}: not from the image or a shipped mount")


@pytest.fixture(scope="module")
def pki(tmp_path_factory):
    out = tmp_path_factory.mktemp("pki")
    subprocess.run([str(COMPOSE / "make-certs.sh"), str(out)], check=True, capture_output=True)
    return out


def test_the_compose_file_is_consistent():
    doc = compose()
    services = doc["services"]
    assert set(services) == {"router", "trim", *SERVICES}
    assert {s["image"] for s in services.values()} == {"ftc-stack:latest"}
    build = services["router"]["build"]
    dockerfile = (COMPOSE / build["context"] / build["dockerfile"]).resolve()
    for line in dockerfile.read_text().splitlines():       # everything the image copies exists
        if line.startswith("COPY "):
            for src in line.split()[1:-1]:
                assert (ROOT / src).exists(), src
    parser = build_parser()
    for name, svc in services.items():
        for mount in svc["volumes"]:
            host = mount.split(":")[0]
            assert host in ("./zenoh", "./certs", "./runs"), mount
        args = [expand(a) for a in svc["command"]]
        assert args[0] == "ftc"
        parsed = parser.parse_args(args[1:])                # every command is one ftc accepts
        for option in ("scenario", "config", "bus_config"):
            value = getattr(parsed, option, None)
            if value and not value.startswith("/runs/"):
                assert in_image(value).exists(), f"{name}: {value}"
        for dep in svc.get("depends_on", {}):
            assert dep in services
        if name in SERVICES:
            assert parsed.bus_config == f"/etc/ftc/zenoh/{SERVICES[name]}.json5"
            assert "router" in svc["depends_on"]
        if "healthcheck" in svc:                             # health on the stack's own liveliness tokens
            check = parser.parse_args(svc["healthcheck"]["test"][2:])
            assert svc["healthcheck"]["test"][:2] == ["CMD", "ftc"] and check.command == "health"
            assert check.service == SERVICES.get(name, "router")
    assert services["fcc"]["depends_on"]["trim"]["condition"] == "service_completed_successfully"
    listen_port = services["router"]["ports"][0].split(":")[1]
    assert zenoh_config("router")["listen"]["endpoints"] == [f"tls/0.0.0.0:{listen_port}"]


def test_zenoh_configs_agree_on_endpoints_certificates_and_identities(pki):
    router = zenoh_config("router")
    port = router["listen"]["endpoints"][0].rsplit(":", 1)[1]
    made = {p.name for p in pki.iterdir()}
    tls = router["transport"]["link"]["tls"]
    assert tls["enable_mtls"] is True
    for value in (tls["root_ca_certificate"], tls["listen_certificate"], tls["listen_private_key"]):
        assert value.startswith(CERT_DIR_IN_IMAGE) and Path(value).name in made
    acl = router["access_control"]
    assert acl["enabled"] and acl["rules"][0]["permission"] == "deny"
    assert acl["rules"][0]["key_exprs"] == ["ftc/*/cmd/*"]
    (subject,) = acl["subjects"]
    assert set(subject["cert_common_names"]) == {"plant", "fcc", "detector"}      # not the ground station
    for name in [*SERVICES.values(), "campaign"]:
        client = zenoh_config(name)
        assert client["mode"] == "client" and client["connect"]["endpoints"] == [f"tls/router:{port}"]
        ctls = client["transport"]["link"]["tls"]
        assert ctls["enable_mtls"] is True and Path(ctls["connect_certificate"]).name == f"{name}.pem"
        assert Path(ctls["connect_private_key"]).name in made and Path(ctls["root_ca_certificate"]).name in made
        cn = subprocess.run(["openssl", "x509", "-in", str(pki / f"{name}.pem"), "-noout", "-subject"],
                            capture_output=True, text=True, check=True).stdout
        assert cn.strip().endswith(f"CN = {name}")


def local_config(pki: Path, name: str, tmp: Path, port: int) -> str:
    """A shipped config for loopback: the certificate folder and the router's address replaced."""
    text = (COMPOSE / "zenoh" / f"{name}.json5").read_text()
    text = text.replace(CERT_DIR_IN_IMAGE, str(pki)).replace("tls/router:7447", f"tls/localhost:{port}")
    text = text.replace("tls/0.0.0.0:7447", f"tls/127.0.0.1:{port}")
    path = tmp / f"{name}.json5"
    path.write_text(text)
    return str(path)


def test_mutual_tls_and_access_control_with_the_shipped_configs(pki, tmp_path):
    from ftc_stack.launcher import free_loopback_port
    port = free_loopback_port()
    router = zenoh.open(zenoh.Config.from_file(local_config(pki, "router", tmp_path, port)))
    sessions = []
    try:
        plant, fcc, ground = (zenoh.open(zenoh.Config.from_file(local_config(pki, n, tmp_path, port)))
                              for n in ("plant", "fcc", "ground_station"))
        sessions += [plant, fcc, ground]
        got, lock = [], threading.Lock()

        def on_sample(sample):
            with lock:
                got.append((str(sample.key_expr), sample.payload.to_bytes()))

        sub = plant.declare_subscriber("ftc/**", on_sample)
        time.sleep(0.5)
        fcc.put("ftc/1/cmd/plant", b"command from the fcc")          # denied by the router
        fcc.put("ftc/1/fcc/actuators", b"telemetry from the fcc")    # allowed
        ground.put("ftc/1/cmd/plant", b"command from the ground station")
        deadline = time.monotonic() + 5
        while len(got) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)
        sub.undeclare()
        with lock:
            assert sorted(got) == [("ftc/1/cmd/plant", b"command from the ground station"),
                                   ("ftc/1/fcc/actuators", b"telemetry from the fcc")]
        # no client certificate of the deployment's CA: no session at all
        stranger = tmp_path / "stranger.json5"
        stranger.write_text(Path(local_config(pki, "fcc", tmp_path, port)).read_text()
                            .replace(f"{pki}/fcc.pem", str(pki / "ca.pem")))
        with pytest.raises(zenoh.ZError):
            sessions.append(zenoh.open(zenoh.Config.from_file(str(stranger))))
    finally:
        for s in sessions:
            s.close()
        router.close()


@pytest.mark.slow
def test_ftc_router_and_health_commands(pki, tmp_path):
    from ftc_stack.launcher import free_loopback_port
    port = free_loopback_port()
    cfg = local_config(pki, "router", tmp_path, port)
    client = local_config(pki, "ground_station", tmp_path, port)
    health = [sys.executable, "-m", "ftc_stack.cli", "health", "--bus-config", client,
              "--timeout", "1"]
    assert subprocess.run(health + ["--service", "router"], capture_output=True).returncode == 2   # none yet
    proc = subprocess.Popen([sys.executable, "-m", "ftc_stack.cli", "router", "--config", cfg],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert "serving" in proc.stdout.readline()
        assert subprocess.run(health + ["--service", "router"], capture_output=True).returncode == 0
        assert subprocess.run(health + ["--service", "fcc"], capture_output=True).returncode == 1   # no FCC
    finally:
        proc.terminate()
        assert proc.wait(timeout=10) == 0
    bad = tmp_path / "bad.json5"
    bad.write_text("{mode: 'router', listen: {endpoints: 5}}")
    run = subprocess.run(shlex.split(f"{sys.executable} -m ftc_stack.cli router --config {bad}"),
                         capture_output=True, text=True)
    assert run.returncode == 2 and "bad Zenoh config" in run.stderr
