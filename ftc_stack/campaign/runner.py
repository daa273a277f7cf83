"""`ftc campaign run`: fly a campaign's scenarios over one bus, in lockstep, several at a time.

The runner is an operator's tool on the bus: it opens one Zenoh session (a router on loopback, or
the bus a config file names), starts each scenario's four services as processes (their own stack,
a vehicle id of its own), and is itself a *granting* lockstep participant of each plant: it lets
the plant run up to the sample before the next fault, sends the fault as a bus command
(injection.py), checks the COMMAND_ACK, and lets it go on. What the ground station recorded from
the bus (telemetry.npz, summary.json, flight.rrd) is then scored (metrics.py).

Ctrl-C or SIGTERM: running scenarios are stopped (their services terminated), finished ones kept,
and the report is written with the rest marked "interrupted" or "not run".
"""

from __future__ import annotations

import json
import logging
import queue
import signal
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from pathlib import Path

import numpy as np
import tomli_w

from ftc_bus import keys, messages, session, signing
from ftc_bus.messages import Command, SampleAck
from ftc_bus.lockstep import LOCKSTEP_PARTICIPANTS
from ftc_bus.node import BusNode
from ftc_stack import scenario as scenario_mod
from ftc_stack.campaign import injection, metrics, spec
from ftc_stack.campaign.report import slug
from ftc_stack.launcher import Stack, free_loopback_port

log = logging.getLogger("campaign")

STARTUP_TIMEOUT_S = 120.0     # imports, trim and bus discovery of four processes, with others busy
ACK_TIMEOUT_S = 5.0
MAV_RESULT_ACCEPTED = 0


class ScenarioFailed(RuntimeError):
    pass


class CampaignBus:
    """The runner's one session, shared by every scenario, and the dispatch of what it hears to
    the scenario flying that vehicle id."""

    def __init__(self, out_dir: Path, bus_config: str | None = None, signing_key: str | None = None):
        self.signing_key = signing_key        # a key file: the runner signs its commands, the services check
        if bus_config:
            cfg = session.load(bus_config)
            self.services_config = str(Path(bus_config).resolve())
        else:
            hub = f"tcp/127.0.0.1:{free_loopback_port()}"
            cfg = session.BusConfig("router", listen=[hub]).validate()
            self.services_config = session.write_peer_config(out_dir / "bus.json", hub)
        self.node = BusNode("campaign", 1, messages.COMP_GROUND_STATION, cfg,
                            system_id=messages.GROUND_STATION_SYSTEM_ID,
                            signing_key=signing.load_key(signing_key) if signing_key else None)
        self.runs: dict[int, "ScenarioRun"] = {}
        self.node.subscribe_states(f"{keys.ROOT}/*/plant/state", self._on_state)
        self.node.subscribe(f"{keys.ROOT}/*/cmd/plant/ack", self._on_ack)

    def _run_for(self, key: str):
        return self.runs.get(keys.vehicle_of(key))

    def _on_state(self, key: str, state: messages.PlantState) -> None:
        run = self._run_for(key)
        if run is not None:
            run.on_state(state.time_usec)

    def _on_ack(self, key: str, msgs) -> None:
        run = self._run_for(key)
        ack = next((m for m in msgs if m.get_type() == "COMMAND_ACK"), None)
        if run is not None and ack is not None:
            run.acks.put((ack.command, ack.result))

    def close(self) -> None:
        self.node.close()


class ScenarioRun:
    """One scenario on its own vehicle id: its stack, its fault injections, its result."""

    def __init__(self, cs: spec.CampaignScenario, out_dir: Path, bus: CampaignBus, vehicle_id: int):
        self.cs = cs
        self.dir = out_dir
        self.bus = bus
        self.vid = vehicle_id
        self.sc = cs.scenario
        self.period_usec = self.sc.period_usec
        self.newest_usec = -1
        self.acks: queue.SimpleQueue = queue.SimpleQueue()
        self.stop_event = threading.Event()
        self.stack: Stack | None = None
        self._seen = threading.Condition()
        self.injections: list[dict] = []

    @property
    def progress(self) -> float:
        return max(0.0, self.newest_usec / 1e6 / self.sc.duration_s)

    def on_state(self, time_usec: int) -> None:
        with self._seen:
            self.newest_usec = max(self.newest_usec, time_usec)
            self._seen.notify_all()

    def stop(self) -> None:
        """Ask the scenario's thread to stop; it stops its own services (never two threads at once
        on one stack, which may still be spawning them)."""
        self.stop_event.set()

    # -- the services' scenario file: no faults (they come over the bus), this vehicle id -----
    def write_scenario(self) -> Path:
        tables = {k: v for k, v in self.cs.tables.items() if k != "faults"}
        if "detector" in tables:          # the numbers flown, not a name: the report stays true if the file changes
            tables["detector"] = scenario_mod.calibrated_detector_table(tables["detector"], self.cs.tables)
        tables["scenario"] = {**tables["scenario"], "vehicle_id": self.vid, "clock": "lockstep"}
        ls = dict(tables.get("lockstep", {}))
        ls["participants"] = list(ls.get("participants", LOCKSTEP_PARTICIPANTS)) + ["campaign"]
        tables["lockstep"] = ls
        path = self.dir / "scenario.toml"
        path.write_text(f"# {self.cs.name}: written by `ftc campaign run`; faults are sent over the bus\n"
                        + tomli_w.dumps(tables))
        scenario_mod.load(path)          # what the services will read must parse
        return path

    # -- lockstep control ---------------------------------------------------------------------
    def _grant(self, time_usec: int) -> None:
        """Let the plant complete the sample at time_usec (and every one before)."""
        if time_usec >= 0:
            self.bus.node.put(keys.progress(self.vid, "campaign"), messages.encode_sample_ack(
                self.bus.node.codec, SampleAck(time_usec, 0, 0)))

    def _alive_or_fail(self) -> None:
        if self.stop_event.is_set():
            raise ScenarioFailed("stopped")
        dead = {n: p.poll() for n, p in self.stack.procs.items() if p.poll() is not None}
        if dead:
            raise ScenarioFailed(f"services exited before their time: {dead}")

    def _wait_for_sample(self, time_usec: int) -> bool:
        """Wait until the plant has published the state at time_usec; False if the plant's run ended."""
        with self._seen:
            while self.newest_usec < time_usec:
                if self.stack.procs["plant"].poll() is not None or self.stop_event.is_set():
                    return False
                self._seen.wait(0.1)
        return True

    def _inject(self, item: injection.Injection) -> None:
        node = self.bus.node
        while not self.acks.empty():
            self.acks.get_nowait()
        node.put(keys.command(self.vid, "plant"), messages.encode_command(
            node.codec, self.vid, Command(item.command, tuple(item.params))))
        try:
            command, result = self.acks.get(timeout=ACK_TIMEOUT_S)
        except queue.Empty:
            raise ScenarioFailed(f"no COMMAND_ACK for {item.what} within {ACK_TIMEOUT_S} s") from None
        self.injections.append({"time_s": item.time_s, "what": item.what, "command": item.command,
                                "params": list(item.params), "result": result})
        if command != item.command or result != MAV_RESULT_ACCEPTED:
            raise ScenarioFailed(f"plant refused {item.what}: COMMAND_ACK command {command} result {result}")
        log.info("%s: t=%.2f s %s accepted", self.cs.name, item.time_s, item.what)

    def _wait_plant_alive(self) -> None:
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while "plant" not in self.bus.node.participants_alive(self.vid):
            self._alive_or_fail()
            if time.monotonic() > deadline:
                raise ScenarioFailed(f"the plant did not come up within {STARTUP_TIMEOUT_S} s")
            time.sleep(0.1)

    def fly(self) -> dict:
        """Fly the scenario; returns what happened (status, error, exit codes, wall time)."""
        start = time.monotonic()
        self.dir.mkdir(parents=True, exist_ok=True)
        schedule = injection.schedule(self.sc, spec.check_model(self.sc))
        token = None
        error = None
        self.bus.runs[self.vid] = self
        try:
            path = self.write_scenario()
            self.stack = Stack(str(path), self.dir, bus_config=self.bus.services_config, echo_alerts=False,
                               signing_key=self.bus.signing_key)
            if self.stop_event.is_set():
                raise ScenarioFailed("stopped")
            self.stack.start()
            self._wait_plant_alive()
            for item in [i for i in schedule if i.sample == 0]:
                self._inject(item)                       # before the first sample
            token = self.bus.node.declare_alive(self.vid)   # the plant starts when it sees this
            for item in [i for i in schedule if i.sample > 0]:
                self._grant((item.sample - 2) * self.period_usec)   # hold at the sample before
                if not self._wait_for_sample((item.sample - 1) * self.period_usec):
                    break                                # the run ended early (aborted): nothing to inject
                self._inject(item)
            self._grant(self.sc.samples * self.period_usec)
            while any(p.poll() is None for p in self.stack.procs.values()):   # the run, then the services' exit
                if self.stop_event.is_set():
                    raise ScenarioFailed("stopped")
                time.sleep(0.05)
        except ScenarioFailed as exc:
            error = str(exc)
        except Exception as exc:        # anything else fails this scenario, never the campaign
            log.exception("%s: could not be flown", self.cs.name)
            error = f"{type(exc).__name__}: {exc}"
        finally:
            if self.stack is not None:
                self.stack.stop()
            if token is not None:
                self.bus.node.undeclare(token)
            self.bus.runs.pop(self.vid, None)
        codes = {} if self.stack is None else {n: p.poll() for n, p in self.stack.procs.items()}
        return {"error": error, "exit_codes": codes, "wall_s": time.monotonic() - start,
                "interrupted": self.stop_event.is_set()}


def score(cs: spec.CampaignScenario, run_dir: Path) -> dict:
    """Metrics and expectations from what the ground station recorded."""
    from plant_service.trim import sensor_channels

    summary = json.loads((run_dir / "summary.json").read_text())
    with np.load(run_dir / "telemetry.npz") as npz:
        telemetry = {k: npz[k] for k in npz.files}
    op = json.loads((run_dir / "operating_point.json").read_text())
    model = spec.check_model(cs.scenario)
    m = metrics.compute(cs.scenario, telemetry, summary, op, tuple(getattr(model, "actuator_names", ())),
                        sensor_channels(cs.scenario.plant_config()))
    return {"metrics": m, "expectations": metrics.evaluate(cs.expectations, m)}


class Campaign:
    """Runs a campaign; `run()` returns one result per scenario, in campaign order."""

    def __init__(self, campaign: spec.Campaign, out_dir: Path, parallel: int | None = None,
                 bus_config: str | None = None, show_progress: bool = True, signing_key: str | None = None,
                 bus_dir: Path | None = None):
        """bus_dir: where the runner writes the bus config of its router (default out_dir; a Dask
        worker uses its own: several workers write one report folder)."""
        self.campaign = campaign
        self.signing_key = signing_key
        self.bus_dir = Path(bus_dir or out_dir)
        self.out_dir = Path(out_dir)
        self.parallel = max(1, parallel or campaign.parallel)
        self.bus_config = bus_config
        self.show_progress = show_progress
        self.active: dict[int, ScenarioRun] = {}
        self.interrupted = False
        self._free_ids: queue.SimpleQueue = queue.SimpleQueue()
        for vid in range(1, 255):
            self._free_ids.put(vid)

    def _fly_one(self, cs: spec.CampaignScenario, bus: CampaignBus) -> dict:
        result = {"index": cs.index, "name": cs.name, "entry": cs.entry, "controller": cs.controller,
                  "description": cs.description, "dir": f"{cs.index:03d}-{slug(cs.name)}"}
        if self.interrupted:
            return {**result, "status": "not run"}
        vid = self._free_ids.get()
        run = ScenarioRun(cs, self.out_dir / result["dir"], bus, vid)
        self.active[cs.index] = run
        try:
            outcome = run.fly()
        finally:
            self.active.pop(cs.index, None)
            self._free_ids.put(vid)
        result.update(injections=run.injections, run={"vehicle_id": vid, **outcome})
        if outcome["interrupted"]:
            return {**result, "status": "interrupted"}
        try:
            result.update(score(cs, run.dir))
        except (OSError, ValueError, KeyError) as exc:
            result.update(status="error", error=outcome["error"] or f"no recording to score: {exc}")
            return result
        passed = all(e["passed"] for e in result["expectations"])
        result["status"] = "error" if outcome["error"] else "passed" if passed else "failed"
        result["error"] = outcome["error"]
        return result

    def run(self) -> list[dict]:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        # both stop the campaign the same way; SIGINT explicitly too, since a process started in
        # the background inherits SIGINT ignored and would never see its Ctrl-C
        # (only the main thread may: on a Dask worker the task's thread leaves them to the worker)
        previous = ({sig: signal.signal(sig, _raise_interrupt) for sig in (signal.SIGTERM, signal.SIGINT)}
                    if threading.current_thread() is threading.main_thread() else {})
        bus = CampaignBus(self.bus_dir, self.bus_config, self.signing_key)
        progress = Progress(self.campaign, self, self.show_progress)
        results: dict[int, dict] = {}
        pool = ThreadPoolExecutor(max_workers=self.parallel, thread_name_prefix="scenario")
        try:
            futures = {pool.submit(self._fly_one, cs, bus): cs for cs in self.campaign.scenarios}
            pending = set(futures)
            try:
                while pending:
                    done, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
                    for f in done:
                        results[futures[f].index] = f.result()
                        progress.finished(results[futures[f].index])
                    progress.update()
            except KeyboardInterrupt:
                self.interrupted = True
                progress.write("campaign: interrupted; stopping the running scenarios, keeping finished results")
                for run in list(self.active.values()):
                    run.stop()
                for f in futures:
                    results[futures[f].index] = f.result()
        finally:
            pool.shutdown(wait=True)
            progress.close()
            bus.close()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        return [results[cs.index] for cs in self.campaign.scenarios]


def _raise_interrupt(_signum, _frame):
    raise KeyboardInterrupt


class Progress:
    """An overall bar and one bar per running scenario (tqdm, on a terminal); one line per
    finished scenario always."""

    def __init__(self, campaign: spec.Campaign, runner: Campaign, enabled: bool):
        import sys

        from tqdm import tqdm

        self.runner = runner
        self.enabled = enabled and sys.stderr.isatty()
        self.total = len(campaign.scenarios)
        self.overall = tqdm(total=self.total, desc="campaign", unit="scenario", position=0,
                            disable=not self.enabled, leave=True)
        self.bars: dict[int, object] = {}
        self.done = 0
        self._tqdm = tqdm

    def update(self) -> None:
        if not self.enabled:
            return
        for index, run in list(self.runner.active.items()):
            bar = self.bars.get(index)
            if bar is None:
                bar = self.bars[index] = self._tqdm(total=100, desc=run.cs.name[:40], unit="%", leave=False,
                                                    position=1 + len(self.bars) % self.runner.parallel,
                                                    bar_format="{desc:<40} {percentage:3.0f}%|{bar}|{postfix}")
            bar.n = min(100, int(100 * run.progress))
            bar.set_postfix_str(f"t = {max(run.newest_usec, 0) / 1e6:.1f} / {run.sc.duration_s:g} s", refresh=False)
            bar.refresh()

    def finished(self, result: dict) -> None:
        bar = self.bars.pop(result["index"], None)
        if bar is not None:
            bar.close()
        self.overall.update(1)
        self.done += 1
        failed = [e["name"] for e in result.get("expectations", []) if not e["passed"]]
        wall = result.get("run", {}).get("wall_s")
        self.write(f"[{self.done}/{self.total}] {result['status'].upper():<11} {result['name']}"
                   + (f"  ({wall:.1f} s)" if wall else "")
                   + (f"  failed: {', '.join(failed)}" if failed else "")
                   + (f"  error: {result['error']}" if result.get("error") else ""))

    def write(self, line: str) -> None:
        self._tqdm.write(line) if self.enabled else print(line, flush=True)

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()
        self.overall.close()
