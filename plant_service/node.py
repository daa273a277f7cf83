"""Plant node: the clock master. Publishes sample k, waits (lockstep) or paces (real time),
applies the held command, and owns fault commands through the fault manager."""

from __future__ import annotations

import json
import logging
import queue
import threading
import time

import numpy as np

from ftc_bus import keys, messages
from ftc_bus.messages import Alert, DecodeError, PlantState, RunStatus
from ftc_bus.node import BusNode
from ftc_stack.scenario import Scenario
from plant_service import fault_commands
from plant_service.faults import MAV_RESULT_UNSUPPORTED
from plant_service.trim import model_for, plant_core_for

log = logging.getLogger("plant")

STARTUP_TIMEOUT_S = 60.0
STATE_REPEAT_S = 0.5           # lockstep: the pending state again on state_repeat after this long without an answer


class RunAborted(RuntimeError):
    """Ends a run early; `kind` is the FTC_FAULT_KIND of the alert that says why."""

    def __init__(self, message: str, kind: str = "PARTICIPANT_LOST"):
        super().__init__(message)
        self.kind = kind


class PlantNode:
    def __init__(self, scenario: Scenario, bus: BusNode):
        self.sc = scenario
        self.bus = bus
        self.vid = scenario.vehicle_id
        model = model_for(scenario)
        self.core = plant_core_for(scenario, model)
        self.m = bus.codec.messages
        self.input_names = model.input_names
        self.late_answers = 0
        self.late_samples: list[int] = []
        self.answer_latency_s: list[float] = []   # state published -> matching command received
        self.alerts_sent = 0
        self._validity_alerted = False
        self._credit: dict[str, int] = {p: -1 for p in scenario.lockstep.participants}
        self._credit_changed = threading.Condition()
        self._actuators = bus.subscribe_queue(keys.actuators(self.vid))
        for p in scenario.lockstep.participants:
            bus.subscribe(keys.progress(self.vid, p), self._on_progress_of(p))
        bus.subscribe(keys.command(self.vid, "plant"), self._on_command)

    # -- bus callbacks ------------------------------------------------------------------------
    def _on_progress_of(self, participant: str):
        def on_progress(_key, msgs) -> None:
            ack = messages.decode_sample_ack(msgs)
            with self._credit_changed:
                self._credit[participant] = max(self._credit[participant], ack.time_usec)
                self._credit_changed.notify_all()
        return on_progress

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
                     messages.encode_command_ack(self.bus.codec, cmd.command, result, messages.GROUND_STATION_SYSTEM_ID))

    # -- helpers ------------------------------------------------------------------------------
    def _run_status(self, state: int, time_usec: int) -> None:
        self.bus.put(keys.run_status(self.vid), messages.encode_run_status(self.bus.codec, RunStatus(
            time_usec, self.core.period_usec, self.sc.samples + 1, self.late_answers, state,
            self.m.FTC_CLOCK_MODE_LOCKSTEP if self.sc.clock == "lockstep" else self.m.FTC_CLOCK_MODE_REALTIME)))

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

    def wait_for_participants(self, timeout_s: float = STARTUP_TIMEOUT_S) -> None:
        needed = {"fcc", *self.sc.lockstep.participants}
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
            try:
                _key, msgs = self._actuators.get(timeout=min(remaining, 0.2))
            except queue.Empty:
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
        window = {p: self.sc.lockstep.window_samples(p) * self.core.period_usec if windowed else 0
                  for p in self._credit}
        with self._credit_changed:
            while True:
                behind = [p for p, t in self._credit.items() if t < time_usec - window[p]]
                if not behind:
                    return
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self.bus.stop_event.is_set():
                    raise RunAborted(f"{', '.join(behind)} stopped acknowledging samples "
                                          f"(waiting for t={time_usec / 1e6:.3f} s)")
                self._credit_changed.wait(min(remaining, 0.2))

    def stats(self, wall_s: float) -> dict:
        lat = np.array(self.answer_latency_s) * 1e6
        return {"samples": self.sc.samples, "wall_s": wall_s, "sim_s_per_wall_s": self.sc.duration_s / wall_s,
                "late_answers": self.late_answers, "first_late_samples": self.late_samples[:20],
                "answer_latency_median_us": float(np.median(lat)) if lat.size else None,
                "answer_latency_p99_us": float(np.percentile(lat, 99)) if lat.size else None}

    # -- the run ------------------------------------------------------------------------------
    def run(self) -> int:
        """Fly the scenario. Returns 0 when every sample was flown, 1 when the run was aborted."""
        ls = self.sc.lockstep
        lockstep = self.sc.clock == "lockstep"
        period_s = self.sc.period_s
        t_usec = 0
        try:
            self.wait_for_participants()
            self._run_status(self.m.FTC_RUN_STATE_RUNNING, 0)
            start = time.monotonic()
            for k in range(self.sc.samples + 1):
                if self.bus.stop_event.is_set():
                    raise RunAborted("stopped by signal")
                state: PlantState = self.core.sample()
                t_usec = state.time_usec
                payload = messages.encode_state(self.bus.codec, state)
                self.bus.put(keys.state(self.vid), payload)
                if k == self.sc.samples:
                    break   # t = duration: closes the run, reports the surfaces of the last interval
                published = time.perf_counter()
                if lockstep:
                    u = self._command_for(t_usec, ls.timeout_s, repeat=payload)
                    if u is None:
                        raise RunAborted(f"fcc gave no answer to sample t={t_usec / 1e6:.3f} s "
                                              f"within {ls.timeout_s} s")
                    self._wait_credit(t_usec, ls.timeout_s)
                else:
                    deadline = start + (k + 1) * period_s
                    u = self._command_for(t_usec, max(0.0, deadline - time.monotonic()))
                    if u is None:
                        self.late_answers += 1   # hold the previous command, as hardware would
                        self.late_samples.append(k)
                if u is not None:
                    self.answer_latency_s.append(time.perf_counter() - published)
                self.core.advance(u)
                self._check_validity(t_usec + self.core.period_usec)
                if not lockstep:
                    time.sleep(max(0.0, start + (k + 1) * period_s - time.monotonic()))
            if lockstep:
                self._wait_credit(t_usec, ls.timeout_s, windowed=False)
            self._run_status(self.m.FTC_RUN_STATE_FINISHED, t_usec)
            log.info("run finished: %d samples, %d late answers, rejections %s", self.sc.samples,
                     self.late_answers, dict(self.bus.codec.rejections))
            log.info("run stats %s", json.dumps(self.stats(time.monotonic() - start)))
            return 0
        except RunAborted as exc:
            prefix = "LOCKSTEP ABORT" if exc.kind == "PARTICIPANT_LOST" else "RUN ABORT"
            self._alert(getattr(self.m, f"FTC_FAULT_KIND_{exc.kind}"), f"{prefix}: {exc}"[:50], t_usec)
            log.error("run aborted: %s", exc)
            self._run_status(self.m.FTC_RUN_STATE_ABORTED, t_usec)
            return 1
