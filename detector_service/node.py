"""Detector node: pairs each state sample with the surfaces the plant then held, runs the damage
front (an alert at its alarm, one naming the case) and the damage detector, publishes residuals
every sample, an alert on every decision change (at most 3 per 10 s of flight: a flapping decision
is rate-limited, its latest state still goes out), the identified damaged model (Â, B̂, f̂0) once a
second and on every decision, and tells the plant how far it has got (lockstep credit). Where the
plant reports each servo's position, the actuator monitor compares them with the FCC's commands
(actuator_monitor.py) and alerts on each servo's failure and recovery (rate-limited per servo the
same way)."""

from __future__ import annotations

import copy
import logging
import queue
import time
from collections import deque

import numpy as np

from detector_service.actuator_monitor import ActuatorEvent, Pattern, servo_commands
from detector_service.alerts import AlertRateLimiter, damage_text
from detector_service.config import DetectorNodeConfig
from detector_service.core import PHI_INDEX
from detector_service.decision import Status
from detector_service.kinematic_bank import ATTITUDE, AXIS_GAIN, RATES, UNISOLATED
from detector_service.system import DetectorSystem
from ftc_bus import keys, messages
from ftc_bus.lockstep import SampleTracker
from ftc_bus.messages import DETECTOR_RESIDUALS, Alert, DecodeError, SampleAck
from ftc_bus.node import BusNode
from ftc_aircraft import air_data
from ftc_aircraft.operating_point import OperatingPoint

log = logging.getLogger("detector")

ACK_EVERY_SAMPLES = 10
MODEL_EVERY_S = 1.0         # the identified damaged model goes out this often (and on every decision)
ALERT_RATE_LIMIT = (3, 10.0)  # at most 3 decision alerts per 10 s of flight time (detector_service/alerts.py)
FINISH_GRACE_POLLS = 10     # × 0.2 s without input after the plant's end of run
COMMAND_WAIT_SAMPLES = 3    # real time: a state waits this many later states for its command, then the last one is held
MAX_COMMANDS_KEPT = 1000    # commands waiting for their state; beyond, the oldest are dropped (counted)
MAX_REPORTS_WAITING = 1000  # lockstep: position reports waiting for their command; beyond, the oldest goes on without
FINISH_COMMAND_WAIT_S = 2.0  # after the last state, how long the last reports wait for the commands on their way


class DetectorNode:
    def __init__(self, config: DetectorNodeConfig, op: OperatingPoint, bus: BusNode):
        self.run_config, cfg = config.run, config.detector
        self.cfg = cfg
        self.bus = bus
        self.vid = config.run.vehicle_id
        self.m = bus.codec.messages
        # ValueError: a configuration that does not fit op, or that the servo model cannot run
        self.system = DetectorSystem(op, cfg)
        self.x0, self.u0 = op.x0.copy(), self.system.damage.u0
        self.input_names = tuple(cfg.inputs)
        self.period = config.run.period_usec
        self.limiter = AlertRateLimiter(Status.HEALTHY, *ALERT_RATE_LIMIT)
        self._suppressed_logged = 0
        self._model_every = max(1, int(round(MODEL_EVERY_S / config.run.period_s)))
        self._previous: messages.PlantState | None = None
        self._lost_before_previous = 0          # samples lost just before it (the kinematic bank's gap)
        self.tracker = SampleTracker(self.period)
        self.alerts: list[Alert] = []
        self.finished_at: int | None = None
        self.lockstep = config.run.clock == "lockstep"
        self.last_sample_usec: int | None = None
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        bus.subscribe_states(keys.state(self.vid), lambda k, s: self.inbox.put(("state", s)))
        bus.subscribe(keys.run_status(self.vid), lambda k, m: self.inbox.put(("run", m)))
        bus.subscribe(keys.actuators(self.vid), lambda k, m: self.inbox.put(("command", m)))
        self.actuator_limiters: dict[str, AlertRateLimiter] = {}
        self.failed_servos: set[str] = set()                      # isolated and not cleared
        self.sensor_limiter = AlertRateLimiter(None, *ALERT_RATE_LIMIT)
        self.output_limiter = AlertRateLimiter(None, *ALERT_RATE_LIMIT)
        self.kinematic_limiter = AlertRateLimiter(None, *ALERT_RATE_LIMIT)
        self.sensor_faults: dict[str, set] = {}                   # per source: the faulty sensors last alerted
        self._commands: dict[int, np.ndarray] = {}                # servo commands by the sample they answer
        self._held_command: np.ndarray | None = None
        self._servo_pending: deque = deque()                      # (t of the command needed, positions)
        self.warm_up()

    def warm_up(self) -> None:
        """Load the compiled kernels from numba's cache now, before the service says it is up (the
        first load costs a process about 0.5 s, which would otherwise fall on the first sample):
        one sample on copies of the damage detector and the actuator monitor (the other banks
        use the same kernels)."""
        copy.deepcopy(self.system.damage).step(np.zeros(len(self.x0)), np.zeros(len(self.u0)))
        if self.system.actuators is not None:
            monitor = copy.deepcopy(self.system.actuators)
            monitor.step(monitor.trim_command, None)

    def _handle(self, kind: str, msgs) -> None:
        """msgs: a sample's decoded messages; for "state", its PlantState."""
        if kind == "state":
            self._on_state(msgs)
            return
        if kind == "command":
            if self.system.actuators is None:       # nothing pairs commands with positions
                return
            cmd = messages.decode_actuators(msgs)
            self._commands[cmd.time_usec] = servo_commands(cmd.elevator_deg, cmd.aileron_deg, cmd.rudder_deg)
            while len(self._commands) > MAX_COMMANDS_KEPT:          # a flood without states cannot grow memory
                del self._commands[min(self._commands)]
                self.bus.codec.reject("command_unpaired", "more commands than states waiting: oldest dropped")
            self._monitor_actuators()
            return
        status = messages.decode_run_status(msgs)
        if status.samples_total:
            self.last_sample_usec = (status.samples_total - 1) * status.period_usec
        if status.state in (self.m.FTC_RUN_STATE_FINISHED, self.m.FTC_RUN_STATE_ABORTED):
            self.finished_at = status.time_usec

    def _on_state(self, state: messages.PlantState) -> None:
        """x(k) is processed when x(k+1) arrives: that sample reports the surfaces the plant held
        over [kT, (k+1)T) (position sensors), so a command the plant did not apply (a late answer
        in real time) never enters the detector's regression."""
        t = state.time_usec
        newest = self.tracker.newest_usec
        missed = self.tracker.observe(t)
        if missed is None:
            self.bus.codec.reject("stale_sample", f"t={t} us after t={newest} us")
            return
        prev = self._previous
        if prev is not None and self.system.actuators is not None:
            # the commands of every sample since the last report; positions only with this one
            for j in range(missed + 1):
                positions = state.servo_deg if j == missed else None
                self._servo_pending.append((prev.time_usec + j * self.period, t, positions))
            self._monitor_actuators()
        if missed:
            self.bus.codec.reject("sample_lost", f"{missed} samples before t={t / 1e6:.3f} s")
            if self.tracker.missed == missed and self.run_config.clock == "lockstep":   # an error; alerted once per run
                m = self.m
                self._publish(t, newest + self.period, m.MAV_SEVERITY_ERROR, m.FTC_FAULT_KIND_SAMPLE_LOST,
                              m.FTC_ALERT_STATE_RAISED, SampleTracker.loss_text(missed, t), float(missed), 0.0,
                              source="detector")
        elif prev is not None:
            u = np.array([getattr(state, n) for n in self.input_names])
            self._process(prev.time_usec, prev.vector(), u, air_data.interval_wind_ftps(prev, state))
        if prev is not None and self.system.kinematic is not None:
            # the kinematic rows need no command: prev is used even before a loss, and the residual
            # after it spans the samples lost
            self._kinematic_step(prev, self._lost_before_previous)
        self._previous, self._lost_before_previous = state, missed
        if self.tracker.received % ACK_EVERY_SAMPLES == 0 or t == self.last_sample_usec:
            self._ack(t)

    def _process(self, t_usec: int, x: np.ndarray, u: np.ndarray, wind_ftps: np.ndarray) -> None:
        step = self.system.step(t_usec / 1e6, x, u, wind_ftps)
        out = step.damage
        for surface, lost, fraction, onset_sample in out.effectiveness:
            self._effectiveness_alert(t_usec, surface, lost, fraction, onset_sample * self.period)
        if (sensed := step.sensor) is not None and (bank := self.system.sensor_bank) is not None:
            now = {(messages.STATE_ORDER[i], "bias") for i in sensed.biased or ()}
            self._sensor_decision(self.sensor_limiter, sensed.changed, sensed.biased, t_usec, "detector.sensor", now,
                                  sensed.onset_sample, sensed.confidence, sensed.explained, bank.cfg.threshold)
        if (checked := step.output) is not None and (output := self.system.output_check) is not None:
            check, channel, _columns = output
            now = {(messages.STATE_ORDER[channel], "bias")} if checked.biased else set()
            status = messages.STATE_ORDER[channel] if checked.biased else None
            self._sensor_decision(self.output_limiter, checked.changed, status, t_usec, "detector.output", now,
                                  checked.onset_sample, checked.confidence, checked.explained, check.cfg.threshold)
        if (front := step.front) is not None and (front.alarm_raised or front.changed):
            self._front_alert(t_usec, front)
        d = out.decision
        cfg = self.system.damage.decision.cfg
        self.bus.put(keys.residuals(self.vid), DETECTOR_RESIDUALS.encode(self.bus.codec, t_usec, {
            "healthy_residual_norm": float(np.linalg.norm(out.healthy_residual / self.system.damage.state_scale)),
            "damaged_residual_norm": float(np.linalg.norm(out.damaged_residual / self.system.damage.state_scale)),
            "healthy_statistic": d.healthy_statistic, "damaged_statistic": d.damaged_statistic,
            "healthy_threshold": cfg.healthy_threshold, "damaged_threshold": cfg.damaged_threshold,
            "healthy_residual_phi_deg": float(np.degrees(out.healthy_residual[PHI_INDEX])),
            "damaged_residual_phi_deg": float(np.degrees(out.damaged_residual[PHI_INDEX])),
            "decision": int(d.status)}))
        if d.changed:
            self.limiter.offer(d.status, (t_usec, d))
        if d.evidence_ended:
            self._latched_alert(t_usec, d.healthy_statistic)
        due = self.limiter.due(t_usec / 1e6)
        if due is not None:
            self._alert(*due)
        if self.limiter.suppressed > self._suppressed_logged:
            self._suppressed_logged = self.limiter.suppressed
            log.info("decision alerts suppressed by the rate limit: %d so far", self.limiter.suppressed)
        if d.changed or (self.system.damage.decision.k - 1) % self._model_every == 0:   # k: samples decided
            self.bus.put(keys.identified_model(self.vid), messages.encode_identified_model(
                self.bus.codec, t_usec, *self.system.damage.identified_damaged_model()))

    def _kinematic_step(self, state: messages.PlantState, lost: int) -> None:
        t_usec = state.time_usec
        kin = self.system.step_kinematic(state.vector(), lost, (state.north_ft, state.east_ft, state.down_ft))
        if kin is None:
            return
        self._sensor_decision(self.kinematic_limiter, kin.changed, kin.pattern, t_usec, "detector.kinematic",
                              {kin.pattern} - {None}, kin.onset_sample, kin.confidence, kin.statistic, 1.0,
                              kin.candidates)
    def _monitor_actuators(self) -> None:
        """Positions reported at (k+1)T against the command that answered sample k, in sample order;
        a command that will not come (_command_lost) is taken as lost and the previous one as held
        (what the plant does)."""
        while self._servo_pending:
            t_cmd, t_usec, positions = self._servo_pending[0]
            command = self._commands.pop(t_cmd, None)
            if command is None:
                if not self._command_lost(t_cmd):
                    return
                self.bus.codec.reject("command_missing", f"no FCC command for t={t_cmd / 1e6:.3f} s: previous one held")
                command = self._held_command
                if command is None:
                    assert self.system.actuators is not None    # only a model with servos reports positions
                    command = self.system.actuators.trim_command
            self._servo_pending.popleft()
            self._held_command = command
            for t in [t for t in self._commands if t < t_cmd]:
                del self._commands[t]                           # answers to samples already decided
            for event in self.system.step_actuators(command, positions):
                limiter = self.actuator_limiters.setdefault(event.servo, AlertRateLimiter(False, *ALERT_RATE_LIMIT))
                limiter.offer(event.failed, event)
                if event.failed:
                    self.failed_servos.add(event.servo)
                else:
                    self.failed_servos.discard(event.servo)
            for limiter in self.actuator_limiters.values():
                due = limiter.due(t_usec / 1e6)
                if due is not None:
                    self._actuator_alert(t_usec, due)

    def _command_lost(self, t_cmd: int) -> bool:
        """Whether the FCC's answer to sample t_cmd will not come. In lockstep the plant waits for
        every answer before it publishes the next sample, and the FCC's commands arrive in their
        order: a missing one is lost only once a later one has come (the FCC skipped the sample: it
        was restarting, the plant was in its safe hold), so the pairing does not depend on how the
        bus interleaves the plant's states with the FCC's commands. In real time a command may
        simply not have been sent in time: lost once COMMAND_WAIT_SAMPLES later states have come."""
        if self.lockstep:
            return len(self._servo_pending) > MAX_REPORTS_WAITING or any(t > t_cmd for t in self._commands)
        return len(self._servo_pending) > COMMAND_WAIT_SAMPLES

    def _await_last_commands(self) -> None:
        """After the last state (lockstep): the commands that answered the last samples left the FCC
        before the plant published it, and may still be on their way; the reports waiting for them
        get them, for at most FINISH_COMMAND_WAIT_S."""
        deadline = time.monotonic() + FINISH_COMMAND_WAIT_S
        while self._servo_pending and self.lockstep and not self.bus.stop_event.is_set():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return
            try:
                kind, msgs = self.inbox.get(timeout=min(remaining, 0.2))
            except queue.Empty:
                continue
            if kind == "command":
                try:
                    self._handle(kind, msgs)
                except DecodeError as exc:
                    self.bus.codec.reject(exc.kind, exc.detail)

    def _actuator_alert(self, t_usec: int, e: ActuatorEvent) -> None:
        m = self.m
        patterns = {Pattern.LOCK_IN_PLACE: m.FTC_FAULT_PATTERN_LOCK_IN_PLACE,
                    Pattern.HARD_OVER: m.FTC_FAULT_PATTERN_HARD_OVER,
                    Pattern.FLOAT: m.FTC_FAULT_PATTERN_FLOAT, Pattern.UNISOLATED: m.FTC_FAULT_PATTERN_UNISOLATED}
        onset_usec = e.onset_sample * self.period
        if e.failed:
            assert e.pattern is not None                      # a failure is always isolated as some pattern
            severity, state = m.MAV_SEVERITY_CRITICAL, m.FTC_ALERT_STATE_RAISED
            text = f"ACTUATOR {e.servo} {e.pattern.value} at {e.position_deg:.1f}deg t={t_usec / 1e6:.2f}s"
        else:
            severity, state = m.MAV_SEVERITY_NOTICE, m.FTC_ALERT_STATE_CLEARED
            text = f"ACTUATOR {e.servo} follows its command again t={t_usec / 1e6:.2f}s"
        self._publish(t_usec, onset_usec, severity, m.FTC_FAULT_KIND_ACTUATOR, state, text, e.residual_mean_deg,
                      e.threshold_deg, source="detector.actuator", component=e.component,
                      pattern=patterns[e.pattern] if e.pattern is not None and e.failed else m.FTC_FAULT_PATTERN_NONE,
                      confidence=e.confidence)

    def _sensor_decision(self, limiter: AlertRateLimiter, changed: bool, status, t_usec: int, *alert) -> None:
        """A sensor bank's decision through its rate limiter; what is due goes out as _sensor_alerts."""
        if changed:
            limiter.offer(status, (t_usec, *alert))
        due = limiter.due(t_usec / 1e6)
        if due is not None:
            self._sensor_alerts(*due)

    def _sensor_alerts(self, t_usec: int, source: str, now: set, onset_sample: int | None, confidence: float,
                       statistic: float, threshold: float, candidates: tuple = ()) -> None:
        """One alert per faulty sensor, now = {(channel, "bias" | "gain")} of this source: those no
        longer in it cleared, the new ones raised (component = 1 + the channel's index in
        PlantState.channels()). From the kinematic bank also UNISOLATED (a sensor fault is certain,
        not yet which: component 0, pattern UNISOLATED, the leading candidates in the text) and
        (attitude, AXIS_GAIN) (a gain of that attitude sensor or of its gyro: component 0, pattern
        SENSOR_GAIN, both named in the text)."""
        m = self.m
        onset_usec = t_usec if onset_sample is None else onset_sample * self.period
        before = self.sensor_faults.get(source, set())
        sensor = "SENSOR output" if source == "detector.output" else "SENSOR"     # §12.2.2.2's check
        patterns = {"bias": m.FTC_FAULT_PATTERN_SENSOR_BIAS, "gain": m.FTC_FAULT_PATTERN_SENSOR_GAIN,
                    AXIS_GAIN: m.FTC_FAULT_PATTERN_SENSOR_GAIN, UNISOLATED[1]: m.FTC_FAULT_PATTERN_UNISOLATED}

        def component(channel: str, kind: str) -> int:
            one_sensor = kind in ("bias", "gain")
            return 1 + messages.PlantState.channels().index(channel) if one_sensor else 0

        def label(channel: str, kind: str) -> str:
            if kind == UNISOLATED[1]:
                return "fault, not isolated yet (leading: " + ", ".join(label(*c) for c in candidates) + ")"
            if kind == AXIS_GAIN:
                return (f"{channel} or {RATES[ATTITUDE.index(channel)]} gain "
                        "(one axis: near-level flight cannot tell them apart)")
            return f"{channel} {kind}"
        for channel, kind in sorted(before - now):
            if kind != UNISOLATED[1]:
                what = f"{label(channel, kind)} gone"
            else:                                  # superseded by what isolates it, or gone unisolated
                what = "fault isolated as " + ", ".join(label(*c) for c in sorted(now)) if now else "fault gone"
            self._publish(t_usec, onset_usec, m.MAV_SEVERITY_NOTICE, m.FTC_FAULT_KIND_SENSOR, m.FTC_ALERT_STATE_CLEARED,
                          f"{sensor} {what} t={t_usec / 1e6:.2f}s", statistic, threshold,
                          source=source, component=component(channel, kind), pattern=patterns[kind])
        for channel, kind in sorted(now - before):
            self._publish(t_usec, onset_usec, m.MAV_SEVERITY_CRITICAL, m.FTC_FAULT_KIND_SENSOR,
                          m.FTC_ALERT_STATE_RAISED, f"{sensor} {label(channel, kind)} t={t_usec / 1e6:.2f}s", statistic,
                          threshold, source=source, component=component(channel, kind), pattern=patterns[kind],
                          confidence=confidence)
        self.sensor_faults[source] = now

    def _effectiveness_alert(self, t_usec: int, surface: str, lost: bool, fraction: float, onset_usec: int) -> None:
        """A surface's identified effectiveness lost (damage inside a block: detector_service/effectiveness.py)."""
        m = self.m
        name = surface.removesuffix("_deg")
        ratio = self.cfg.effectiveness.ratio[self.cfg.effectiveness.inputs.index(surface)]
        component = 1 + tuple(messages.ACTUATOR_CHANNELS).index(surface)   # the dialect's numbering
        if lost:
            self._publish(t_usec, onset_usec, m.MAV_SEVERITY_CRITICAL, m.FTC_FAULT_KIND_DAMAGE,
                          m.FTC_ALERT_STATE_RAISED, f"DAMAGE {name} effect {100 * fraction:.0f}% t={t_usec / 1e6:.2f}s",
                          fraction, ratio, source="detector.effect", component=component)
        else:
            self._publish(t_usec, t_usec, m.MAV_SEVERITY_NOTICE, m.FTC_FAULT_KIND_DAMAGE, m.FTC_ALERT_STATE_CLEARED,
                          f"{name} effect back {100 * fraction:.0f}% t={t_usec / 1e6:.2f}s", fraction,
                          ratio, source="detector.effect", component=component)

    def _front_alert(self, t_usec: int, front) -> None:
        """The damage front's alarm (UNISOLATED: an abrupt change is certain, the case is being chosen) and its
        declaration: the case (pattern CASE_<n>) and the surface whose effectiveness it changes
        most (component, the dialect's control channel; 0: none). With a servo isolated as failed
        the declaration is a COUPLING warning (alerts.damage_text): a surface stuck off its command
        changes the aircraft's response as a damage case does."""
        m, h = self.m, front.declared
        if front.alarm_raised:
            bank = self.system.front
            assert bank is not None
            leading = ", ".join(f"case {c.case} {c.name}" for c in bank.leading())
            # a WARNING that claims no damage yet: a servo failure changes the response as abruptly
            # (the actuator monitor names it within the isolation window, the declaration is then COUPLING)
            self._publish(t_usec, t_usec, m.MAV_SEVERITY_WARNING, m.FTC_FAULT_KIND_DAMAGE, m.FTC_ALERT_STATE_RAISED,
                          f"ABRUPT CHANGE t={t_usec / 1e6:.2f}s, isolating (leading: {leading})", front.statistic, 1.0,
                          source="detector.front", pattern=m.FTC_FAULT_PATTERN_UNISOLATED)
        if h is None:
            return
        onset_usec = front.onset_sample * self.period if front.onset_sample is not None else t_usec
        structural, coupling = damage_text(t_usec / 1e6, onset_usec / 1e6, self.failed_servos)
        channel = h.affected_inputs[0] if h.affected_inputs else None
        component = 1 + tuple(messages.ACTUATOR_CHANNELS).index(channel) if channel in messages.ACTUATOR_CHANNELS else 0
        pattern = getattr(m, f"FTC_FAULT_PATTERN_CASE_{h.case}", m.FTC_FAULT_PATTERN_NONE)
        surfaces = ", ".join(n.removesuffix("_deg") for n in h.affected_inputs) or "no control surface"
        text = f"DAMAGE case {h.case} {h.name} ({surfaces}) t={t_usec / 1e6:.2f}s onset~{onset_usec / 1e6:.2f}s"
        self._publish(t_usec, onset_usec, m.MAV_SEVERITY_CRITICAL if structural else m.MAV_SEVERITY_WARNING,
                      m.FTC_FAULT_KIND_DAMAGE, m.FTC_ALERT_STATE_RAISED, text if structural else coupling,
                      front.statistic, 1.0, source="detector.front", component=component, pattern=pattern)

    def _alert(self, t_usec: int, d) -> None:
        m = self.m
        onset_usec = t_usec if d.onset_sample is None else d.onset_sample * self.period
        if d.status == Status.DAMAGED:
            kind, state = m.FTC_FAULT_KIND_DAMAGE, m.FTC_ALERT_STATE_RAISED
            structural, text = damage_text(t_usec / 1e6, onset_usec / 1e6, self.failed_servos)
            severity = m.MAV_SEVERITY_CRITICAL if structural else m.MAV_SEVERITY_WARNING
            statistic, threshold = d.healthy_statistic, self.system.damage.decision.cfg.healthy_threshold
        elif d.status == Status.DISTURBANCE:
            severity, kind, state = m.MAV_SEVERITY_WARNING, m.FTC_FAULT_KIND_DISTURBANCE, m.FTC_ALERT_STATE_RAISED
            text = f"DISTURBANCE: no model fits t={t_usec / 1e6:.2f}s"
            statistic, threshold = d.damaged_statistic, self.system.damage.decision.cfg.damaged_threshold
        else:
            severity, kind, state = m.MAV_SEVERITY_NOTICE, m.FTC_FAULT_KIND_DAMAGE, m.FTC_ALERT_STATE_CLEARED
            text = f"HEALTHY again t={t_usec / 1e6:.2f}s"
            statistic, threshold = d.healthy_statistic, self.system.damage.decision.cfg.healthy_threshold
        self._publish(t_usec, onset_usec, severity, kind, state, text, statistic, threshold)

    def _latched_alert(self, t_usec: int, statistic: float) -> None:
        """A latched damage whose evidence ended (the models have re-adapted to the damaged
        aircraft): the same condition, updated, not cleared (decision.py)."""
        m, raised = self.m, next((a for a in reversed(self.alerts) if a.source == "detector.damage"), None)
        if raised is None or raised.kind != m.FTC_FAULT_KIND_DAMAGE or raised.state != m.FTC_ALERT_STATE_RAISED:
            return          # the declaration itself is still held back by the rate limit
        what = "DAMAGE" if raised.severity == m.MAV_SEVERITY_CRITICAL else "COUPLING"     # alerts.damage_text
        self._publish(t_usec, raised.onset_usec, raised.severity, raised.kind, raised.state,
                      f"{what} latched t={t_usec / 1e6:.2f}s: models re-adapted", statistic, raised.threshold)

    def _publish(self, t_usec: int, onset_usec: int, severity: int, kind: int, state: int, text: str,
                 statistic: float, threshold: float, source: str = "detector.damage", **fields) -> None:
        alert = Alert(time_usec=t_usec, onset_usec=onset_usec, alert_id=len(self.alerts) + 1, severity=severity,
                      kind=kind, state=state, source=source, text=text, statistic=statistic, threshold=threshold,
                      **fields)
        self.alerts.append(alert)
        log.warning("%s", text)
        self.bus.put(keys.alerts(self.vid), messages.encode_alert(self.bus.codec, alert))

    def _ack(self, t_usec: int) -> None:
        self.bus.put(keys.progress(self.vid, "detector"), messages.encode_sample_ack(
            self.bus.codec, SampleAck(t_usec, self.tracker.received, self.tracker.missed)))

    def run(self) -> int:
        idle_after_finish, code = 0, 0
        while not self.bus.stop_event.is_set():
            try:
                kind, msgs = self.inbox.get(timeout=0.2)
            except queue.Empty:
                if self.finished_at is not None:
                    idle_after_finish += 1
                    if idle_after_finish >= FINISH_GRACE_POLLS:   # aborted run: the rest never comes
                        break
                elif gone := self.bus.plant_gone(self.vid):
                    log.error("detector: ending the run: %s", gone)
                    code = 1
                    break
                continue
            try:
                self._handle(kind, msgs)
            except DecodeError as exc:
                self.bus.codec.reject(exc.kind, exc.detail)
            if self.finished_at is not None and self.tracker.newest_usec >= self.finished_at:
                self._await_last_commands()
                break
        if self.tracker.newest_usec >= 0:           # a run that never reached us has nothing to acknowledge
            self._ack(self.tracker.newest_usec)
        log.info("detector done: %d samples, %d missed, %d alerts (%d decision changes rate-limited), rejections %s, "
                 "servo position reports unusable %d", self.tracker.received, self.tracker.missed, len(self.alerts),
                 self.limiter.suppressed + sum(x.suppressed for x in self.actuator_limiters.values()),
                 dict(self.bus.codec.rejections), self.system.actuators.rejected if self.system.actuators else 0)
        return code
