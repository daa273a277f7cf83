"""FCC node: answers every state sample with an actuator command, computed in the subscriber's
callback (the lockstep critical path), then publishes its status (reference, error, parameters).

Operator interface (requests on ftc/<vid>/cmd/fcc): the MAVLink parameter protocol over
fcc_service.parameters (answers PARAM_VALUE on ftc/<vid>/fcc/params), and SET_ATTITUDE_TARGET as
the reference when FTC_REF_SRC = 1. With a checkpoint path the adaptive state is saved after every
sample; `resume` starts from it (a restarted FCC answers the plant's repeated state, or the first
sample of the plant's safe hold it sees, re-engaging from the measured state)."""

from __future__ import annotations

import copy
import logging
import threading

import numpy as np

from fcc_service import checkpoint, parameters
from fcc_service.controller import FlightController
from ftc_bus import keys, messages
from ftc_bus.messages import ActuatorCommand, FCC_STATUS
from ftc_bus.node import BusNode
from fcc_service.config import FccNodeConfig
from ftc_aircraft.operating_point import OperatingPoint, OperatingSchedule

log = logging.getLogger("fcc")


class FccNode:
    def __init__(self, config: FccNodeConfig, op: OperatingPoint, bus: BusNode, checkpoint_path: str | None = None,
                 resume: bool = False):
        self.run_config, self.reference = config.run, config.reference
        self.bus = bus
        self.vid = config.run.vehicle_id
        if abs(op.period_s - config.run.period_s) > 1e-12:
            raise ValueError(f"operating point was made for T = {op.period_s} s, scenario flies "
                             f"T = {config.run.period_s} s")
        self.x0, self.state_names = op.x0.copy(), list(op.state_names)
        self.controller = FlightController(op, config.loop, config.law)
        self.schedule = OperatingSchedule(op)
        self.last_time_usec = -1
        self.last_payload = b""
        self.samples_missed = 0
        self.checkpoint_path = checkpoint_path
        self._fingerprint = checkpoint.fingerprint(op, config.law, config.loop, config.reference)
        if resume:
            if not checkpoint_path:
                raise ValueError("resume needs a checkpoint path")
            saved = checkpoint.load(checkpoint_path, self._fingerprint)     # CheckpointError: a ValueError
            self.controller = saved["controller"]
            self.last_time_usec, self.last_payload = saved["last_time_usec"], saved["last_payload"]
            self.samples_missed = saved["samples_missed"]
            log.info("resumed from %s at t=%.3f s", checkpoint_path, self.last_time_usec / 1e6)
        self.params = parameters.Parameters(self.controller)
        if resume:
            for name, value in saved["parameters"].items():
                self.params.set(name, value)
        self.setpoint = np.zeros(len(config.reference.offsets))   # r from SET_ATTITUDE_TARGET (Δ, rad)
        # a resumed FCC repeats its last status when the plant next speaks to it: it may not have gone
        # out before the kill (the ground station drops it if it had)
        self._repeat_status = saved["last_status"] if resume else None
        self.finished = threading.Event()        # the run ended and its last sample was answered
        self.run_ended = threading.Event()       # the plant said FINISHED or ABORTED
        self._final_usec: int | None = None
        self.lockstep = config.run.clock == "lockstep"
        self._lock = threading.Lock()
        self.warm_up()                           # before the subscriptions: it answers from the first state
        bus.subscribe_states(keys.state(self.vid), self._on_state)
        bus.subscribe_states(keys.state_repeat(self.vid), self._on_state)
        bus.subscribe(keys.run_status(self.vid), self._on_run_status)
        bus.subscribe(keys.command(self.vid, "fcc"), self._on_request, signed=True)
        bus.sim_time_usec = lambda: max(self.last_time_usec, 0)

    def warm_up(self) -> None:
        """Load the compiled kernels from numba's cache now, before the service says it is up (the
        first load costs a process about 0.5 s, which would otherwise fall on the first sample):
        one sample on a copy of the controller, at trim."""
        copy.deepcopy(self.controller).step(self.x0, np.zeros(len(self.setpoint)), None)

    @property
    def saturated_samples(self) -> int:
        return self.controller.saturated_samples

    def _on_run_status(self, _key, msgs) -> None:
        status = messages.decode_run_status(msgs)
        m = self.bus.codec.messages
        if status.state not in (m.FTC_RUN_STATE_FINISHED, m.FTC_RUN_STATE_ABORTED):
            return
        with self._lock:
            self._final_usec = status.time_usec
            self.run_ended.set()
            # the closing sample may still be on its way (another key): finish once it is answered
            if status.state == m.FTC_RUN_STATE_ABORTED or self.last_time_usec >= status.time_usec:
                self.finished.set()

    def _on_state(self, _key, state: messages.PlantState) -> None:
        with self._lock:
            if self._repeat_status is not None:
                self.bus.put(keys.fcc_status(self.vid), self._repeat_status)
                self._repeat_status = None
            if state.time_usec == self.last_time_usec:      # the plant asked again: same answer
                self.bus.put(keys.actuators(self.vid), self.last_payload)
                return
            if state.time_usec < self.last_time_usec:
                self.bus.codec.reject("stale_sample", f"t={state.time_usec} us after t={self.last_time_usec} us")
                return
            period = self.run_config.period_usec
            if state.time_usec % period:
                self.bus.codec.reject("off_grid_sample", f"t={state.time_usec} us is not a multiple of T")
                return
            gap = (state.time_usec - self.last_time_usec) // period - 1 if self.last_time_usec >= 0 else 0
            if gap > 0:          # samples flown without us (a restart, the plant's safe hold): take over smoothly
                self.samples_missed += gap
                self.controller.reengage(state.vector(), {n: getattr(state, n) for n in self.controller.input_names})
                log.warning("%d samples flown without this FCC before t=%.3f s: re-engaged from the measured "
                            "state", gap, state.time_usec / 1e6)
            k = state.time_usec // period
            r = (self.setpoint.copy() if self.params.reference_source == parameters.REFERENCE_SETPOINT
                 else self.reference.at(k * self.run_config.period_s))
            if self.schedule.changes:
                self.controller.move_trim(*self.schedule.at(k * self.run_config.period_s))
            step = self.controller.step(state.vector(), r, state.airspeed_ftps)
            cmd = ActuatorCommand(state.time_usec, **step.commands)
            payload = messages.encode_actuators(self.bus.codec, cmd, self.lockstep)
            self.last_time_usec, self.last_payload = state.time_usec, payload
            status = None
            if self.checkpoint_path:        # before the answer: the file is never behind the plant
                status = self._status_payload(state, r, step, cmd)
                checkpoint.save(self.checkpoint_path, self._fingerprint, {
                    "controller": self.controller, "last_time_usec": self.last_time_usec,
                    "last_payload": payload, "last_status": status, "samples_missed": self.samples_missed,
                    "parameters": {n: self.params.get(n) for n in self.params.names}})
            self.bus.put(keys.actuators(self.vid), payload)     # the answer first: the plant waits for it
            self.bus.put(keys.fcc_status(self.vid), status or self._status_payload(state, r, step, cmd))
            if self._final_usec is not None and state.time_usec >= self._final_usec:
                self.finished.set()

    def _on_request(self, _key, msgs) -> None:
        """Parameter protocol and setpoints from the operator."""
        with self._lock:
            for msg in msgs:
                kind = msg.get_type()
                if kind == "PARAM_REQUEST_LIST":
                    for name in self.params.names:
                        self._param_value(name)
                elif kind == "PARAM_REQUEST_READ":
                    name = messages.char_field(msg.param_id) if msg.param_index < 0 else \
                        (self.params.names[msg.param_index] if msg.param_index < len(self.params.names) else "")
                    if name in self.params.table:
                        self._param_value(name)
                    else:
                        self.bus.codec.reject("unknown_parameter", f"PARAM_REQUEST_READ {name or msg.param_index}")
                elif kind == "PARAM_SET":
                    name = messages.char_field(msg.param_id)
                    refused = self.params.set(name, msg.param_value)
                    if refused:
                        self.bus.codec.reject("param_refused", refused)
                    else:
                        log.info("parameter %s = %g", name, msg.param_value)
                    if name in self.params.table:
                        self._param_value(name)          # the value in effect, changed or not
                elif kind == "SET_ATTITUDE_TARGET":
                    try:
                        self.setpoint = parameters.attitude_reference(list(msg.q), self.x0, self.state_names,
                                                                      len(self.setpoint))
                    except ValueError as exc:                # the previous setpoint stays
                        self.bus.codec.reject("setpoint_refused", str(exc))
                else:
                    self.bus.codec.reject("unexpected_message", f"{kind} on the FCC's command key")

    def _param_value(self, name: str) -> None:
        names = self.params.names
        m = self.bus.codec.messages
        msg = m.MAVLink_param_value_message(name.encode(), self.params.get(name), m.MAV_PARAM_TYPE_REAL32,
                                            len(names), names.index(name))
        self.bus.put(keys.fcc_params(self.vid), self.bus.codec.encode(msg))

    def _status_payload(self, state, r, step, cmd) -> bytes:
        status = {"m2": step.mrac.m2, "epsilon_norm": float(np.linalg.norm(step.mrac.epsilon)),
                  "epsilon_over_m": float(np.linalg.norm(step.mrac.epsilon) / np.sqrt(step.mrac.m2)),
                  "elevator_deg": cmd.elevator_deg, "aileron_deg": cmd.aileron_deg, "rudder_deg": cmd.rudder_deg,
                  "throttle_frac": cmd.throttle_frac, "saturated_samples": self.controller.saturated_samples,
                  "channels": len(r), "adapting": float(self.controller.mrac.adapt),
                  # r_i below are the schedule's; the heading loop's correction of the bank one is this
                  "bank_from_heading_rad": self.controller.bank_from_heading_rad,
                  **self.controller.parameter_norms()}
        for i in range(len(r)):
            status.update({f"r{i + 1}_rad": r[i], f"ym{i + 1}_rad": step.ym[i], f"y{i + 1}_rad": step.y[i],
                           f"e{i + 1}_rad": step.mrac.e[i]})
        return FCC_STATUS.encode(self.bus.codec, state.time_usec, status)

