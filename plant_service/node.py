"""Plant node: the clock master. Publishes sample k, waits (lockstep) or paces (real time),
applies the held command, and owns fault commands through the fault manager.

Participants come and go (liveliness tokens): a lockstep participant whose token disappears is no
longer waited for, and one that comes back is credited from the sample it joins at. When the FCC's
token disappears the plant enters a **safe hold**: from the first sample left unanswered it holds
the trim surfaces and throttle (model.u_trim), paced by the wall clock (an operator's time to bring
the FCC back is real time), raises a SAFE HOLD alert and says FTC_RUN_STATE_SAFE_HOLD; it leaves
the hold as soon as an FCC answers again, and ends the run after lockstep.safe_hold_max_s.

The plant leaves the bus last: after its end-of-run status it waits (at most LEAVE_LAST_S) for the
other services of its vehicle to leave, each on seeing that status. Closing at once could drop the
status while it still sits in the plant's send queue to a busy peer, which would then wait for it
(every consumer also ends its run once the plant has been gone PLANT_GONE_S: ftc_bus.node)."""

from __future__ import annotations

import copy
import json
import logging
import queue
import threading
import time
from typing import Any

import numpy as np

from ftc_bus import keys, messages
from ftc_bus.messages import Alert, DecodeError, PlantState, RunStatus
from ftc_bus.node import BusNode
from plant_service import fault_commands
from plant_service.config import PlantNodeConfig
from plant_service.faults import MAV_RESULT_UNSUPPORTED
from plant_service.trim import model_for, plant_core_for

log = logging.getLogger("plant")

STARTUP_TIMEOUT_S = 60.0
LEAVE_LAST_S = 5.0             # after the end of the run, the longest the plant waits for the others to leave
CONSUMERS = frozenset(messages.SERVICE_COMPONENTS) - {"plant"}   # the services that act on the end of the run
STATE_REPEAT_S = 0.5           # lockstep: the pending state again on state_repeat after this long without an answer
_WAKE: Any = (None, None)      # put in the actuator queue when a token changes: the wait looks again


class RunAborted(RuntimeError):
    """Ends a run early; `kind` is the FTC_FAULT_KIND of the alert that says why."""

    def __init__(self, message: str, kind: str = "PARTICIPANT_LOST"):
        super().__init__(message)
        self.kind = kind


class PlantNode:
    def __init__(self, config: PlantNodeConfig, bus: BusNode):
        self.run_config, self.lockstep = config.run, config.lockstep
        self.bus = bus
        self.vid = config.run.vehicle_id
        model = model_for(config.plant)
        self.core = plant_core_for(config.plant, model)
        self.m = bus.codec.messages
        self.input_names = model.input_names
        self.late_answers = 0
        self.late_samples: list[int] = []
        self.answer_latency_s: list[float] = []   # state published -> matching command received
        self.alerts_sent = 0
        self._validity_alerted = False
        self._credit: dict[str, int] = {p: -1 for p in config.lockstep.participants}
        self._credit_changed = threading.Condition()
        self._alive: set[str] = set()            # services whose liveliness tokens are up
        self._running = False
        self._published_usec = -1                # the newest state sample put on the bus
        self._last_answer_usec = -1              # the newest sample an FCC answered
        self.hold: dict | None = None            # the safe hold in progress
        self.holds: list[dict] = []              # every safe hold of the run
        self.warm_up()
        self._actuators = bus.subscribe_queue(keys.actuators(self.vid))
        for p in config.lockstep.participants:
            bus.subscribe(keys.progress(self.vid, p), self._on_progress_of(p))
        bus.subscribe(keys.command(self.vid, "plant"), self._on_command, signed=True)
        bus.sim_time_usec = lambda: max(self._published_usec, 0)
        bus.watch_liveliness(self.vid, self._on_liveliness)

    # -- bus callbacks ------------------------------------------------------------------------
    def _on_progress_of(self, participant: str):
        def on_progress(_key, msgs) -> None:
            ack = messages.decode_sample_ack(msgs)
            with self._credit_changed:
                self._credit[participant] = max(self._credit[participant], ack.time_usec)
                self._credit_changed.notify_all()
        return on_progress

    def _on_liveliness(self, service: str, alive: bool) -> None:
        rejoined = alive and self._running and service not in self._alive
        with self._credit_changed:
            if rejoined and service in self._credit:
                # a participant that rejoins cannot acknowledge samples it never saw
                self._credit[service] = max(self._credit[service], self._published_usec)
            (self._alive.add if alive else self._alive.discard)(service)
            self._credit_changed.notify_all()
        self._actuators.put(_WAKE)
        if rejoined:     # what the run is (its last sample, the clock mode) for the one that joins
            self._run_status(self.m.FTC_RUN_STATE_SAFE_HOLD if self.hold else self.m.FTC_RUN_STATE_RUNNING,
                             max(self._published_usec, 0))
        if self._running and (service == "fcc" or service in self._credit):
            log.warning("%s %s at t=%.3f s", service, "is back" if alive else "lost (liveliness token gone)",
                        self._published_usec / 1e6)

    def _leave_last(self) -> None:
        """Wait until no other service of this vehicle is on the bus (they saw the end of the run),
        at most LEAVE_LAST_S."""
        self._running = False            # their leaving is no loss
        deadline = time.monotonic() + LEAVE_LAST_S
        with self._credit_changed:
            while self._alive & CONSUMERS and not self.bus.stop_event.is_set():
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    log.warning("leaving before %s (still on the bus %.0f s after the end of the run)",
                                ", ".join(sorted(self._alive & CONSUMERS)), LEAVE_LAST_S)
                    return
                self._credit_changed.wait(min(remaining, 0.2))

    def _fcc_lost(self) -> bool:
        """True when the run should fly on in safe hold: the FCC's token is gone and holds are allowed."""
        return self.lockstep.safe_hold_max_s > 0 and "fcc" not in self._alive

    def _on_command(self, _key, msgs) -> None:
        cmd = messages.decode_command(msgs)
        m = self.m
        channels = self.core.faults.sensor_channels
        servos = tuple(getattr(self.core.model, "actuator_names", ()))
        translators = {   # command -> the fault it asks for (fault_commands; Unsupported when it cannot)
            m.FTC_CMD_SET_DAMAGE: fault_commands.damage_command,
            m.FTC_CMD_SET_SENSOR_FAULT: lambda p: fault_commands.sensor_command(p, channels),
            m.FTC_CMD_SET_SENSOR_SIGNAL_BIAS: lambda p: fault_commands.signal_bias_command(p, channels),
            m.FTC_CMD_SET_WIND: fault_commands.wind_command,
            m.FTC_CMD_SET_WIND_PERIODIC: fault_commands.periodic_wind_command,
            m.MAV_CMD_INJECT_FAILURE: lambda p: fault_commands.translate(m, int(p[0]), int(p[1]), int(p[2]), p[3],
                                                                         servos),
        }
        result = MAV_RESULT_UNSUPPORTED
        if cmd.command in translators:
            try:
                result = self.core.faults.request(translators[cmd.command](cmd.params))
            except (ValueError, OverflowError) as exc:     # Unsupported, or int() of a NaN/inf parameter
                log.warning("command %d %s refused: %s", cmd.command, cmd.params, exc)
        self.bus.put(keys.command_ack(self.vid, "plant"),
                     messages.encode_command_ack(self.bus.codec, cmd.command, result,
                                                 messages.GROUND_STATION_SYSTEM_ID))

    # -- helpers ------------------------------------------------------------------------------
    def _run_status(self, state: int, time_usec: int) -> None:
        self.bus.put(keys.run_status(self.vid), messages.encode_run_status(self.bus.codec, RunStatus(
            time_usec, self.core.period_usec, self.run_config.samples + 1, self.late_answers, state,
            self.m.FTC_CLOCK_MODE_LOCKSTEP if self.run_config.clock == "lockstep" else self.m.FTC_CLOCK_MODE_REALTIME)))

    def _alert(self, kind: int, text: str, time_usec: int, severity: int | None = None) -> None:
        self.alerts_sent += 1
        log.error(text)
        self.bus.put(keys.alerts(self.vid, "plant"), messages.encode_alert(self.bus.codec, Alert(
            time_usec=time_usec, onset_usec=time_usec, alert_id=self.alerts_sent,
            severity=self.m.MAV_SEVERITY_CRITICAL if severity is None else severity, kind=kind,
            state=self.m.FTC_ALERT_STATE_RAISED, source="plant", text=text)))

    def _check_validity(self, t_usec: int) -> None:
        """Alert once when the model leaves its valid range; end the run if it diverged."""
        problem = self.core.model.validity(self.core.x)
        if problem is None:
            return
        if problem.startswith("diverged"):
            raise RunAborted(f"plant {problem}", kind="SIMULATION_VALIDITY")
        if not self._validity_alerted:
            self._validity_alerted = True
            self._alert(self.m.FTC_FAULT_KIND_SIMULATION_VALIDITY, f"SIM VALIDITY: {problem}"[:50], t_usec,
                        self.m.MAV_SEVERITY_WARNING)

    def warm_up(self) -> None:
        """Load the compiled kernels from numba's cache now, before the service says it is up (the
        first load costs a process about 0.5 s, which would otherwise fall on the first sample):
        one sample on a copy of the plant."""
        core = copy.deepcopy(self.core)
        core.sample()
        core.advance(None)

    def wait_for_participants(self, timeout_s: float = STARTUP_TIMEOUT_S) -> None:
        needed = {"fcc", *self.lockstep.participants}
        deadline = time.monotonic() + timeout_s
        while not self.bus.stop_event.is_set():
            missing = needed - self.bus.participants_alive()
            if not missing:
                return
            if time.monotonic() > deadline:
                raise RunAborted(f"participants never came up: {sorted(missing)}")
            time.sleep(0.05)

    def _command_for(self, time_usec: int, timeout_s: float, repeat: bytes | None = None) -> np.ndarray | None:
        """The command answering sample time_usec, or None at the time-out; stale ones dropped.
        repeat: the state payload, put again on state_repeat every STATE_REPEAT_S without an answer
        (a restarted FCC resumes on it)."""
        deadline = time.monotonic() + timeout_s
        next_repeat = time.monotonic() + STATE_REPEAT_S
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or self.bus.stop_event.is_set():
                return None
            if repeat is not None and time.monotonic() >= next_repeat:
                self.bus.put(keys.state_repeat(self.vid), repeat)
                next_repeat += STATE_REPEAT_S
            if self._fcc_lost():
                return None
            try:
                _key, msgs = self._actuators.get(timeout=min(remaining, 0.2))
            except queue.Empty:
                continue
            if msgs is None:              # _WAKE: a liveliness token changed
                continue
            try:
                cmd = messages.decode_actuators(msgs)
            except DecodeError as exc:
                self.bus.codec.reject(exc.kind, exc.detail)
                continue
            if cmd.time_usec == time_usec:
                return np.array([getattr(cmd, name) for name in self.input_names])
            if cmd.time_usec > time_usec:
                self.bus.codec.reject("future_command", f"command for t={cmd.time_usec} us at t={time_usec} us")
            # older: a late answer to a sample already integrated; dropped

    def _wait_credit(self, time_usec: int, timeout_s: float, windowed: bool = True) -> None:
        """Block until every lockstep participant has acknowledged sample time_usec, less its
        credit window (0 for a granting participant) when `windowed`."""
        deadline = time.monotonic() + timeout_s
        window = {p: self.lockstep.window_samples(p) * self.core.period_usec if windowed else 0
                  for p in self._credit}
        with self._credit_changed:
            while True:
                behind = [p for p, t in self._credit.items() if t < time_usec - window[p] and p in self._alive]
                if not behind:
                    return
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self.bus.stop_event.is_set():
                    raise RunAborted(f"{', '.join(behind)} stopped acknowledging samples "
                                          f"(waiting for t={time_usec / 1e6:.3f} s)")
                self._credit_changed.wait(min(remaining, 0.2))

    def stats(self, wall_s: float) -> dict:
        lat = np.array(self.answer_latency_s) * 1e6
        return {"samples": self.run_config.samples, "wall_s": wall_s,
                "sim_s_per_wall_s": self.run_config.duration_s / wall_s,
                "late_answers": self.late_answers, "first_late_samples": self.late_samples[:20],
                "safe_holds": self.holds,
                "answer_latency_median_us": float(np.median(lat)) if lat.size else None,
                "answer_latency_p99_us": float(np.percentile(lat, 99)) if lat.size else None}

    # -- safe hold ----------------------------------------------------------------------------
    def _hold_sample(self, k: int, t_usec: int) -> np.ndarray:
        """The trim input for sample k of a safe hold (entered here when not in one yet)."""
        if self.hold is None:
            after = (t_usec - self._last_answer_usec) // self.core.period_usec
            self.hold = {"start_s": t_usec / 1e6, "samples_after_last_answer": int(after), "samples": 0,
                         "wall0": time.monotonic(), "k0": k}
            self._alert(self.m.FTC_FAULT_KIND_PARTICIPANT_LOST,
                        f"SAFE HOLD: fcc lost, trim from t={t_usec / 1e6:.2f}"[:50], t_usec)
            self._run_status(self.m.FTC_RUN_STATE_SAFE_HOLD, t_usec)
        if (t_usec / 1e6 - self.hold["start_s"]) >= self.lockstep.safe_hold_max_s:
            raise RunAborted(f"fcc lost for {self.lockstep.safe_hold_max_s:g} s of safe hold")
        self.hold["samples"] += 1
        return np.array(self.core.model.u_trim, dtype=float)

    def _end_hold(self, t_usec: int, fcc_back: bool = True) -> None:
        hold, self.hold = self.hold, None
        assert hold is not None
        hold["end_s"] = t_usec / 1e6
        self.holds.append({k: v for k, v in hold.items() if k not in ("wall0", "k0")})
        if not fcc_back:                  # the run ended in the hold
            return
        self._alert(self.m.FTC_FAULT_KIND_PARTICIPANT_LOST, f"SAFE HOLD END: fcc back at t={t_usec / 1e6:.2f}"[:50],
                    t_usec, self.m.MAV_SEVERITY_NOTICE)
        self._run_status(self.m.FTC_RUN_STATE_RUNNING, t_usec)

    # -- the run ------------------------------------------------------------------------------
    def run(self) -> int:
        """Fly the scenario. Returns 0 when every sample was flown, 1 when the run was aborted."""
        ls = self.lockstep
        lockstep = self.run_config.clock == "lockstep"
        period_s = self.run_config.period_s
        t_usec = 0
        try:
            self.wait_for_participants()
            self._running = True
            self._run_status(self.m.FTC_RUN_STATE_RUNNING, 0)
            start = time.monotonic()
            for k in range(self.run_config.samples + 1):
                if self.bus.stop_event.is_set():
                    raise RunAborted("stopped by signal")
                state: PlantState = self.core.sample()
                t_usec = state.time_usec
                payload = messages.encode_state(self.bus.codec, state)
                self.bus.put(keys.state(self.vid), payload)
                self._published_usec = t_usec
                if k == self.run_config.samples:
                    break   # t = duration: closes the run, reports the surfaces of the last interval
                published = time.perf_counter()
                if lockstep:
                    u = self._command_for(t_usec, ls.timeout_s, repeat=payload)
                else:
                    deadline = start + (k + 1) * period_s
                    u = self._command_for(t_usec, max(0.0, deadline - time.monotonic()))
                if u is None and self._fcc_lost():
                    u = self._hold_sample(k, t_usec)
                elif u is None and lockstep:
                    raise RunAborted(f"fcc gave no answer to sample t={t_usec / 1e6:.3f} s within {ls.timeout_s} s")
                elif u is None:
                    self.late_answers += 1   # hold the previous command, as hardware would
                    self.late_samples.append(k)
                else:
                    self._last_answer_usec = t_usec
                    self.answer_latency_s.append(time.perf_counter() - published)
                    if self.hold is not None:
                        self._end_hold(t_usec)
                if lockstep:
                    self._wait_credit(t_usec, ls.timeout_s)
                self.core.advance(u)
                self._check_validity(t_usec + self.core.period_usec)
                if not lockstep:
                    time.sleep(max(0.0, start + (k + 1) * period_s - time.monotonic()))
                elif self.hold is not None:   # a lockstep hold is paced by the wall clock, from its first sample
                    time.sleep(max(0.0, self.hold["wall0"] + (k - self.hold["k0"] + 1) * period_s - time.monotonic()))
            if lockstep:
                self._wait_credit(t_usec, ls.timeout_s, windowed=False)
            if self.hold is not None:
                self._end_hold(t_usec, fcc_back=False)
            self._run_status(self.m.FTC_RUN_STATE_FINISHED, t_usec)
            log.info("run finished: %d samples, %d late answers, rejections %s", self.run_config.samples,
                     self.late_answers, dict(self.bus.codec.rejections))
            log.info("run stats %s", json.dumps(self.stats(time.monotonic() - start)))
            self._leave_last()
            return 0
        except RunAborted as exc:
            prefix = "LOCKSTEP ABORT" if exc.kind == "PARTICIPANT_LOST" else "RUN ABORT"
            self._alert(getattr(self.m, f"FTC_FAULT_KIND_{exc.kind}"), f"{prefix}: {exc}"[:50], t_usec)
            log.error("run aborted: %s", exc)
            self._run_status(self.m.FTC_RUN_STATE_ABORTED, t_usec)
            self._leave_last()
            return 1
        finally:
            self._running = False
