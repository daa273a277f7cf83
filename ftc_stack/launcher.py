"""`ftc up`: the four services as separate OS processes on the embedded loopback bus.

The plant is the hub (it listens on a free loopback port chosen here, so several stacks on one
machine never cross-talk); the others connect to it. Ctrl-C or SIGTERM stops every child
(SIGTERM, then SIGKILL after a grace period): no orphans.

`ftc up --vehicle B.toml --vehicle C.toml ...` flies a fleet (`Fleet`): each vehicle's plant, FCC
and detector in vehicle-<vid>/ of the run folder, one ground station for all of them, and a Zenoh
router in the launcher that every service connects to (several plants cannot all be the hub).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from ftc_bus import session, signing
from ftc_bus.errors import ConfigError
from ftc_stack import scenario as scenario_mod

GRACE_S = 5.0


def free_loopback_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Stack:
    """The running processes of one stack; `stop()` is safe to call any number of times."""

    def __init__(self, scenario_path: str, out_dir: Path, viewer: str = "record", hub: str | None = None,
                 log_level: str = "info", bus_config: str | None = None, echo_alerts: bool = True,
                 fcc_checkpoint: bool = False, ground_args: tuple[str, ...] = (),
                 services: tuple[str, ...] = ("plant", "fcc", "detector", "ground"), signing_key: str | None = None,
                 wrap: dict[str, list[str]] | None = None):
        """bus_config: a bus config file every service uses (e.g. peers of a campaign's router), or
        one per service ({"plant": ..., "fcc": ...}: each its own client identity); without it the
        plant is the hub of this stack's own loopback bus. wrap: a command prefix per service
        (e.g. ["ip", "netns", "exec", "host-2"] to start it on another network host). echo_alerts: the ground
        station's alert lines to our stdout (else to its log). fcc_checkpoint: the FCC saves its
        adaptive state (fcc_checkpoint.pkl in the run folder), so `resume_fcc` can resume it.
        viewer: the ground station's mode (ground_station/dashboard.py); ground_args: more of its
        options (e.g. the web viewer's ports). services: the ones this stack runs (a fleet runs
        one ground station for several stacks). signing_key: a key file every service gets
        (ftc_bus.signing: commands signed by the ground station, checked by the plant and the FCC)."""
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.scenario_path = str(self.out_dir / "scenario.toml")
        if Path(scenario_path).resolve() != Path(self.scenario_path).resolve():
            shutil.copy(scenario_path, self.scenario_path)
        self.op_path = str(self.out_dir / "operating_point.json")
        self.hub = hub or f"tcp/127.0.0.1:{free_loopback_port()}"
        self.viewer = viewer
        self.ground_args = tuple(ground_args)
        self.services = tuple(services)
        self.log_level = log_level
        self.bus_config = bus_config
        self.echo_alerts = echo_alerts
        self.signing_key = signing_key
        self.wrap = dict(wrap or {})
        self.procs: dict[str, subprocess.Popen] = {}
        self.fcc_args = ["--operating-point", self.op_path]
        if fcc_checkpoint:
            self.fcc_args += ["--checkpoint", str(self.out_dir / "fcc_checkpoint.pkl")]

    def _spawn(self, name: str, *args: str) -> None:
        env = dict(os.environ, **{session.HUB_ENV: self.hub})
        env.pop(session.CONFIG_ENV, None)
        log = open(self.out_dir / f"{name}.log", "a" if name in self.procs else "w")   # a restart appends
        cmd = [*self.wrap.get(name, ()), sys.executable, "-m", "ftc_stack.cli", name, "--scenario",
               self.scenario_path, "--log-level", self.log_level, *args]
        bus_config = self.bus_config.get(name) if isinstance(self.bus_config, dict) else self.bus_config
        if bus_config:
            cmd += ["--bus-config", bus_config]
        if self.signing_key:
            cmd += ["--signing-key", self.signing_key]
        # stderr (logs) to a file per service; the ground station's stdout (alerts) to ours
        self.procs[name] = subprocess.Popen(cmd, env=env, stderr=log,
                                            stdout=None if name == "ground" and self.echo_alerts else log,
                                            stdin=subprocess.DEVNULL)

    def start(self) -> None:
        from plant_service import trim
        sc = scenario_mod.load(self.scenario_path)
        plant = sc.plant_config()
        trim.write(trim.model_for(plant), self.op_path, plant)
        for name in ("plant", "fcc", "detector", "ground"):
            if name in self.services:
                self.respawn(name)

    def respawn(self, name: str, *extra: str) -> None:
        """Start a service (again, after `kill`: its log is appended to) with its usual arguments."""
        args = {"plant": (), "fcc": self.fcc_args, "detector": ("--operating-point", self.op_path),
                "ground": ("--out", str(self.out_dir), "--viewer", self.viewer, *self.ground_args)}
        self._spawn(name, *args[name], *extra)

    def kill(self, name: str) -> None:
        """SIGKILL a service (no goodbye: its liveliness token vanishes, its sockets just close)."""
        proc = self.procs[name]
        proc.kill()
        proc.wait()

    def resume_fcc(self) -> None:
        """Start the FCC again from its checkpoint (after `kill("fcc")`): it answers the sample
        the plant waits on, or the first one of the plant's safe hold it sees."""
        if "--checkpoint" not in self.fcc_args:
            raise ValueError("resume_fcc needs a stack started with fcc_checkpoint=True")
        self.respawn("fcc", "--resume")

    def wait(self, timeout_s: float | None = None) -> dict[str, int | None]:
        """Wait for the plant to finish the run and the others to follow; returns exit codes."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        order = [name for name in ("plant", "ground", "detector", "fcc") if name in self.procs]
        for name in order:
            proc = self.procs[name]
            while proc.poll() is None:
                if deadline is not None and time.monotonic() > deadline:
                    self.stop()
                    break
                # a service that died early must not leave the plant waiting for its time-out
                time.sleep(0.05)
        return {name: p.poll() for name, p in self.procs.items()}

    def stop(self) -> None:
        procs = list(self.procs.values())
        for proc in procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        end = time.monotonic() + GRACE_S
        for proc in procs:
            try:
                proc.wait(timeout=max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


class Fleet:
    """Several vehicles on one bus: a Stack without ground station per vehicle, one ground station
    for all, and the router they connect to (held by this process while the fleet flies)."""

    def __init__(self, scenario_paths: list[str], out_dir: Path, viewer: str = "record",
                 ground_args: tuple[str, ...] = (), signing_key: str | None = None):
        scenarios = [scenario_mod.load(p) for p in scenario_paths]
        ids = [sc.vehicle_id for sc in scenarios]
        if len(set(ids)) != len(ids):
            raise ConfigError(f"a fleet needs distinct vehicle ids, the scenarios have {ids}")
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        hub = f"tcp/127.0.0.1:{free_loopback_port()}"
        self.router = session.open_session(session.BusConfig("router", listen=[hub]).validate())
        bus_config = session.write_peer_config(self.out_dir / "bus.json", hub)
        self.stacks = [Stack(p, self.out_dir / f"vehicle-{vid}", hub=hub, bus_config=bus_config,
                             echo_alerts=False, services=("plant", "fcc", "detector"), signing_key=signing_key)
                       for p, vid in zip(scenario_paths, ids)]
        others = [arg for st in self.stacks[1:] for arg in ("--vehicle", st.scenario_path)]
        self.stacks.append(Stack(self.stacks[0].scenario_path, self.out_dir, hub=hub, bus_config=bus_config,
                                 viewer=viewer, ground_args=(*others, *ground_args), services=("ground",),
                                 signing_key=signing_key))

    @property
    def procs(self) -> dict[str, subprocess.Popen]:
        return {f"{name}-{i + 1}" if name != "ground" else name: p
                for i, st in enumerate(self.stacks) for name, p in st.procs.items()}

    def start(self) -> None:
        for st in self.stacks:
            st.start()

    def wait(self, timeout_s: float | None = None) -> dict[str, int | None]:
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        for st in self.stacks:
            st.wait(None if deadline is None else max(0.1, deadline - time.monotonic()))
        return {name: p.poll() for name, p in self.procs.items()}

    def stop(self) -> None:
        for st in self.stacks:
            st.stop()
        if self.router is not None:
            self.router.close()
            self.router = None


def up(args) -> int:
    out = Path(args.out) if args.out else Path("runs") / time.strftime("%Y%m%d-%H%M%S")
    try:
        for path in [args.scenario, *args.vehicle]:     # a bad file is named before anything starts, and
            scenario_mod.load(path).preflight()        # so is a setting the FCC or the detector would refuse
        if args.signing_key:
            signing.load_key(args.signing_key)     # a bad key file is named before anything starts
        stack = (Fleet([args.scenario, *args.vehicle], out, viewer=args.viewer, signing_key=args.signing_key)
                 if args.vehicle else Stack(args.scenario, out, viewer=args.viewer, signing_key=args.signing_key))
    except ConfigError as exc:
        print(f"ftc up: {exc}", file=sys.stderr)
        return 2
    stopping = {"signal": None}

    def on_signal(signum, _frame):
        stopping["signal"] = signum
        raise KeyboardInterrupt

    # Explicitly for both: a launcher started in the background inherits SIGINT ignored.
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    print(f"ftc up: flying {', '.join([args.scenario, *args.vehicle])}; logs and recording in {out}/", flush=True)
    try:
        stack.start()
        codes = stack.wait()
    except KeyboardInterrupt:
        print("\nftc up: stopping all services ...", flush=True)
        stack.stop()
        codes = {name: p.poll() for name, p in stack.procs.items()}
    finally:
        stack.stop()
    for summary_path in sorted(out.glob("summary.json")) or sorted(out.glob("vehicle-*/summary.json")):
        summary = json.loads(summary_path.read_text())
        print(f"\nVehicle {summary['vehicle_id']} ({summary['scenario']}), alert timeline (sim time):")
        for a in summary["alerts"] or [{"time_s": float("nan"), "severity_name": "-", "source": "-",
                                        "text": "(no alerts)"}]:
            print(f"  t={a['time_s']:8.2f} s  {a['severity_name']:<8} {a['source']:<16} {a['text']}")
        print(f"Samples recorded by the ground station: {summary['samples_received']}, "
              f"missed: {summary['samples_missed']}; run {summary['run_state']}")
    viewer = Path(sys.executable).parent / "rerun"
    print(f"Rerun recording: {out / 'flight.rrd'}  (view with: {viewer if viewer.exists() else 'rerun'} "
          f"{out / 'flight.rrd'}); alert history: {out / 'alerts.sqlite'} (ftc alerts --db ...)")
    print(f"Service exit codes: {codes}")
    return 0 if all(c == 0 for c in codes.values()) else 1
