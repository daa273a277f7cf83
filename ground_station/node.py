"""Ground-station node: subscribes to ftc/<vid>/** of each vehicle it monitors, records telemetry to
Rerun (one entity tree per vehicle), prints every alert with its sim time, keeps the alert history,
acknowledges state samples (it is a lockstep participant of every vehicle: it must see every
sample), and at the end of the run writes each vehicle's summary and telemetry arrays (in the run
folder for one vehicle, in vehicle-<vid>/ of it for several)."""

from __future__ import annotations

import json
import logging
import queue
import sqlite3
import time
from pathlib import Path

import numpy as np
import rerun as rr

from ftc_bus import dialect, keys, messages
from ftc_bus.lockstep import RunConfig, SampleTracker
from ftc_bus.messages import DETECTOR_RESIDUALS, FCC_STATUS, DecodeError, SampleAck
from ftc_bus.node import BusNode
from ground_station.alert_history import AlertHistory
from ground_station.recorder import DETECTOR_SERIES, FCC_ROLL_SERIES, FCC_SERIES, STATE_SERIES, TRUTH_SERIES, Recorder

log = logging.getLogger("ground_station")

FLUSH_EVERY_SAMPLES = 250
ACK_EVERY_SAMPLES = 10
STRAGGLER_WAIT_S = 1.0         # quiet time after the end of the run before the summary is written
LOSS_GRACE_S = 0.25            # a token's end waits this long for the goodbye or the run's end before it is a loss
LOSS_JUDGE_PERIOD_S = 0.05
SEVERITY_NAMES = dialect.enum_names("MAV_SEVERITY")


class VehicleTrack:
    """What the ground station keeps of one vehicle: its run, its Rerun series, its sample
    bookkeeping and its alerts."""

    def __init__(self, run: RunConfig, stream: rr.RecordingStream, out_dir: Path):
        self.run = run
        self.vid = run.vehicle_id
        self.recorder = Recorder(stream, self.vid)
        self.out_dir = Path(out_dir)
        self.period = run.period_usec
        self.tracker = SampleTracker(self.period)
        self.last_sample_usec: int | None = None
        self.finished: messages.RunStatus | None = None
        self.last_fcc_status_usec = -1
        self.alerts: list[dict] = []
        self.alert_wall_s: list[float] = []        # when each alert reached this ground station (Unix time)
        self.lost: set[str] = set()                 # services whose tokens went away mid-run
        self.leaving: set[str] = set()              # services that said goodbye (MAV_STATE_POWEROFF)
        self.pending_loss: dict[str, tuple[float, int]] = {}   # token gone: since (monotonic s), at sim time
        self.first_sample_s: float | None = None    # > 0 for a ground station that joined mid-run
        self.plant_gone_logged = False


class GroundStationNode:
    def __init__(self, runs: RunConfig | list[RunConfig], bus: BusNode, stream: rr.RecordingStream, out_dir: Path,
                 print_alert=print, history: AlertHistory | None = None, serving_url: str | None = None,
                 bridge=None):
        """runs: one per vehicle monitored (distinct vehicle ids). serving_url: the web viewer
        this ground station serves; after the run it keeps serving it until stopped (SIGINT,
        SIGTERM), so the flight can still be looked at."""
        runs = [runs] if isinstance(runs, RunConfig) else list(runs)
        ids = [run.vehicle_id for run in runs]
        if not ids or len(set(ids)) != len(ids):
            raise ValueError(f"the ground station needs one scenario per vehicle, with distinct vehicle ids: {ids}")
        self.bus = bus
        self.m = bus.codec.messages
        self.stream = stream
        self.out_dir = Path(out_dir)
        self.vehicles = {run.vehicle_id: VehicleTrack(run, stream, self.out_dir if len(runs) == 1
                                                      else self.out_dir / f"vehicle-{run.vehicle_id}")
                         for run in runs}
        self.print_alert = print_alert
        self.history = history
        self.serving_url = serving_url
        self.bridge = bridge            # ground_station.mavlink_bridge.MavlinkBridge, or None
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._losses_judged_at = 0.0
        for vid in self.vehicles:
            bus.subscribe(keys.vehicle(vid), lambda k, m: self.inbox.put((k, m)), wanted=self._records)
            bus.watch_liveliness(vid, lambda service, alive, vid=vid: self.inbox.put(
                (keys.liveliness(vid, service), alive)))     # handled on the run thread (SQLite, Rerun)

    @staticmethod
    def _records(key: str) -> bool:
        """The streams this ground station records (others on ftc/<vid>/** are not even decoded)."""
        producer, topic = key.rsplit("/", 2)[-2:]
        return topic in ("state", "status", "residuals", "alerts", "run", "heartbeat")

    def _on(self, key: str, msgs) -> None:
        v = self.vehicles.get(keys.vehicle_of(key))
        if v is None:
            return
        if any(msg.get_srcSystem() != v.vid for msg in msgs):   # another vehicle's frame on this one's key
            self.bus.codec.reject("vehicle_mismatch", f"system {msgs[0].get_srcSystem()} on {key}")
            return
        producer, topic = key.rsplit("/", 2)[-2:]
        if producer == "plant" and topic == "state":
            s = messages.decode_state(msgs)
            if self._count_state(v, s.time_usec):
                v.recorder.add(s.time_usec / 1e6, s.__dict__, STATE_SERIES)
                v.recorder.add(s.time_usec / 1e6, s.truth_values(), TRUTH_SERIES)
                v.recorder.pose(s.time_usec / 1e6, s.phi_rad, s.theta_rad, s.psi_rad,
                                (s.north_ft, s.east_ft, s.down_ft))
                if self.bridge is not None:
                    self.bridge.on_state(v.vid, s)
        elif producer == "fcc" and topic == "status":
            t, values = FCC_STATUS.decode(msgs)
            if t <= v.last_fcc_status_usec:       # a resumed FCC repeats its last status
                self.bus.codec.reject("stale_status", f"FCC status t={t} us after t={v.last_fcc_status_usec} us")
                return
            v.last_fcc_status_usec = t
            v.recorder.add(t / 1e6, values, FCC_SERIES + (FCC_ROLL_SERIES if values.get("channels") == 3 else ()))
        elif producer == "detector" and topic == "residuals":
            t, values = DETECTOR_RESIDUALS.decode(msgs)
            v.recorder.add(t / 1e6, values, DETECTOR_SERIES)
        elif topic == "alerts":
            self._on_alert(v, messages.decode_alert(msgs))
        elif topic == "heartbeat":
            if any(m.get_type() == "HEARTBEAT" and m.system_status == self.m.MAV_STATE_POWEROFF for m in msgs):
                v.leaving.add(producer)             # it says goodbye: its token's end is no loss
        elif producer == "plant" and topic == "run":
            status = messages.decode_run_status(msgs)
            if status.samples_total:
                v.last_sample_usec = (status.samples_total - 1) * status.period_usec
            if status.state in (self.m.FTC_RUN_STATE_FINISHED, self.m.FTC_RUN_STATE_ABORTED):
                v.finished = status

    def _on_liveliness(self, key: str, alive: bool) -> None:
        """A service of a vehicle gone (its token: killed, frozen past its lease, cut off) or back.
        A loss is alerted after LOSS_GRACE_S (see _judge_losses); a return after an alerted loss
        at once."""
        v = self.vehicles.get(keys.vehicle_of(key))
        service = key.rsplit("/", 1)[-1]
        if v is None or service == self.bus.service:
            return
        if not alive:
            v.pending_loss.setdefault(service, (time.monotonic(), max(v.tracker.newest_usec, 0)))
            return
        v.leaving.discard(service)                   # a new process of it
        v.pending_loss.pop(service, None)            # back within the grace: nothing to say
        if service in v.lost and v.finished is None:
            v.lost.discard(service)
            self._participant_alert(v, service, alive=True, t_usec=max(v.tracker.newest_usec, 0))

    def _judge_losses(self) -> None:
        """Alert the losses older than LOSS_GRACE_S, unless the run ended or the service said goodbye
        (a last heartbeat with MAV_STATE_POWEROFF): both can reach us a moment after its token's
        end, by another path."""
        now = time.monotonic()
        if now - self._losses_judged_at < LOSS_JUDGE_PERIOD_S:   # not on every sample of every vehicle
            return
        self._losses_judged_at = now
        for v in self.vehicles.values():
            for service, (since, t_usec) in list(v.pending_loss.items()):
                if now - since < LOSS_GRACE_S:
                    continue
                del v.pending_loss[service]
                if v.finished is not None or service in v.leaving:
                    log.info("vehicle %d: %s left", v.vid, service)
                else:
                    v.lost.add(service)
                    self._participant_alert(v, service, alive=False, t_usec=t_usec)

    def _plant_gone(self, v: VehicleTrack) -> bool:
        """The plant left without an end of run this station saw (ftc_bus.node.PLANT_GONE_S): the
        run ends for this vehicle, its summary says run_state "unknown"."""
        gone = self.bus.plant_gone(v.vid)
        if gone and not v.plant_gone_logged:
            v.plant_gone_logged = True
            log.error("ground station: ending the run: %s", gone)
        return gone is not None

    def _participant_alert(self, v: VehicleTrack, service: str, alive: bool, t_usec: int) -> None:
        m = self.m
        severity = (m.MAV_SEVERITY_NOTICE if alive else
                    m.MAV_SEVERITY_CRITICAL if service in ("fcc", "plant") else m.MAV_SEVERITY_WARNING)
        self._on_alert(v, messages.Alert(
            time_usec=t_usec, onset_usec=t_usec, alert_id=0, severity=severity, kind=m.FTC_FAULT_KIND_PARTICIPANT_LOST,
            state=m.FTC_ALERT_STATE_CLEARED if alive else m.FTC_ALERT_STATE_RAISED, source="ground_station",
            text=f"{service.upper()} {'BACK' if alive else 'LOST'}: liveliness token {'up' if alive else 'gone'}",
            component=messages.SERVICE_COMPONENTS.get(service, 0)))

    def _count_state(self, v: VehicleTrack, t_usec: int) -> bool:
        """Count a state sample of vehicle v; False for a stale or repeated one (then not recorded)."""
        newest = v.tracker.newest_usec
        missed = v.tracker.observe(t_usec)
        if missed is None:
            self.bus.codec.reject("stale_sample", f"vehicle {v.vid}: t={t_usec} us after t={newest} us")
            return False
        if missed:
            self.bus.codec.reject("sample_lost",
                                  f"vehicle {v.vid}: {missed} state samples before t={t_usec / 1e6:.3f} s")
            if v.tracker.missed == missed and v.run.clock == "lockstep":   # an error; alerted once per run
                m = self.m
                self._on_alert(v, messages.Alert(
                    time_usec=t_usec, onset_usec=newest + v.period, alert_id=0, severity=m.MAV_SEVERITY_ERROR,
                    kind=m.FTC_FAULT_KIND_SAMPLE_LOST, state=m.FTC_ALERT_STATE_RAISED, source="ground_station",
                    text=SampleTracker.loss_text(missed, t_usec), statistic=float(missed)))
        if v.first_sample_s is None:
            v.first_sample_s = t_usec / 1e6
        if v.tracker.received % FLUSH_EVERY_SAMPLES == 0:
            v.recorder.flush()
        if v.tracker.received % ACK_EVERY_SAMPLES == 0 or t_usec == v.last_sample_usec:
            self.bus.put(keys.progress(v.vid, "ground_station"), messages.encode_sample_ack(
                self.bus.codec, SampleAck(t_usec, v.tracker.received, v.tracker.missed)))
        return True

    def _on_alert(self, v: VehicleTrack, alert: messages.Alert) -> None:
        entry = {"time_s": alert.time_usec / 1e6, "onset_s": alert.onset_usec / 1e6, "severity": alert.severity,
                 "severity_name": SEVERITY_NAMES.get(alert.severity, str(alert.severity)), "kind": alert.kind,
                 "state": alert.state, "source": alert.source, "text": alert.text,
                 "statistic": alert.statistic, "threshold": alert.threshold, "component": alert.component,
                 "pattern": alert.pattern, "confidence": alert.confidence}
        v.alerts.append(entry)
        v.alert_wall_s.append(time.time())       # apart from the alert: the alerts are deterministic, this is not
        if self.history is not None:
            try:
                self.history.record(v.vid, alert)
            except sqlite3.Error as exc:      # e.g. the disk is full: the alert still shows, counted
                self.bus.codec.reject("alert_history", f"alert {alert.alert_id} not persisted: {exc}")
        v.recorder.alert(entry["time_s"], alert.severity, f"[{alert.source}] {alert.text}")
        if self.bridge is not None:
            self.bridge.on_alert(v.vid, alert.severity, alert.text)
        vehicle = f"vehicle {v.vid}  " if len(self.vehicles) > 1 else ""
        self.print_alert(f"ALERT  {vehicle}t={entry['time_s']:8.2f} s  {entry['severity_name']:<8} {alert.source:<16} "
                         f"{alert.text}")

    def run(self) -> int:
        last_arrival = time.monotonic()
        while not self.bus.stop_event.is_set():
            try:
                key, msgs = self.inbox.get(timeout=0.1)
                if isinstance(msgs, bool):           # a liveliness change (watch_liveliness)
                    self._on_liveliness(key, msgs)
                else:
                    self._on(key, msgs)
                if not key.endswith("/heartbeat"):   # the plant beats on until we leave (it leaves last)
                    last_arrival = time.monotonic()  # rejected input does not keep the run open
            except queue.Empty:
                pass
            except DecodeError as exc:
                self.bus.codec.reject(exc.kind, exc.detail)
            self._judge_losses()
            # after the end of every run, stragglers (the last FCC status, alerts) until the bus is quiet
            if all(v.finished is not None or self._plant_gone(v) for v in self.vehicles.values()) \
                    and time.monotonic() - last_arrival > STRAGGLER_WAIT_S and self.inbox.empty():
                break
        for v in self.vehicles.values():
            v.recorder.flush()
        self.stream.flush()
        if self.history is not None:
            self.history.close()
        code = max(self.write_summary(v) for v in self.vehicles.values())
        if self.bridge is not None:
            self.bridge.close()
        if self.serving_url and not self.bus.stop_event.is_set():
            self.print_alert(f"run over: the web viewer keeps serving {self.serving_url} until Ctrl-C")
            while not self.bus.stop_event.wait(0.5):
                pass
        return code

    def write_summary(self, v: VehicleTrack) -> int:
        v.out_dir.mkdir(parents=True, exist_ok=True)
        np.savez(v.out_dir / "telemetry.npz", **v.recorder.arrays())
        run_state = None if v.finished is None else v.finished.state
        summary = {"scenario": v.run.name, "vehicle_id": v.vid, "first_sample_s": v.first_sample_s,
                   "samples_received": v.tracker.received,
                   "samples_missed": v.tracker.missed, "alerts": v.alerts, "alerts_received_unix_s": v.alert_wall_s,
                   "run_state": {self.m.FTC_RUN_STATE_FINISHED: "finished",
                                 self.m.FTC_RUN_STATE_ABORTED: "aborted"}.get(run_state, "unknown"),
                   "late_answers": None if v.finished is None else v.finished.late_answers,
                   "rejections": dict(self.bus.codec.rejections)}
        (v.out_dir / "summary.json").write_text(json.dumps(summary, indent=1))
        log.info("ground station done with vehicle %d: %d samples recorded, %d missed, %d alerts", v.vid,
                 v.tracker.received, v.tracker.missed, len(v.alerts))
        return 0 if summary["run_state"] == "finished" else 1
