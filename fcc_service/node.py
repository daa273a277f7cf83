"""FCC node: answers every state sample with an actuator command, computed in the subscriber's
callback (the lockstep critical path), then publishes its status (reference, error, parameters)."""

from __future__ import annotations

import logging
import threading

import numpy as np

from fcc_service.controller import FlightController
from ftc_bus import keys, messages
from ftc_bus.messages import ActuatorCommand, FCC_STATUS
from ftc_bus.node import BusNode
from ftc_stack.scenario import Scenario

log = logging.getLogger("fcc")


class FccNode:
    def __init__(self, scenario: Scenario, op: dict, bus: BusNode):
        self.sc = scenario
        self.bus = bus
        self.vid = scenario.vehicle_id
        if abs(op["period_s"] - scenario.period_s) > 1e-12:
            raise ValueError(f"operating point was made for T = {op['period_s']} s, scenario flies "
                             f"T = {scenario.period_s} s")
        self.controller = FlightController(op, scenario.loop, scenario.fcc)
        self.last_time_usec = -1
        self.last_payload = b""
        self.samples_missed = 0
        self.finished = threading.Event()        # the run ended and its last sample was answered
        self.run_ended = threading.Event()       # the plant said FINISHED or ABORTED
        self._final_usec: int | None = None
        self.lockstep = scenario.clock == "lockstep"
        self._lock = threading.Lock()
        bus.subscribe(keys.state(self.vid), self._on_state)
        bus.subscribe(keys.run_status(self.vid), self._on_run_status)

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

    def _on_state(self, _key, msgs) -> None:
        state = messages.decode_state(msgs)
        with self._lock:
            if state.time_usec == self.last_time_usec:      # the plant asked again: same answer
                self.bus.put(keys.actuators(self.vid), self.last_payload)
                return
            if state.time_usec < self.last_time_usec:
                self.bus.codec.reject("stale_sample", f"t={state.time_usec} us after t={self.last_time_usec} us")
                return
            period = self.sc.period_usec
            if state.time_usec % period:
                self.bus.codec.reject("off_grid_sample", f"t={state.time_usec} us is not a multiple of T")
                return
            if self.last_time_usec >= 0:
                self.samples_missed += (state.time_usec - self.last_time_usec) // period - 1
            k = state.time_usec // period
            r = self.sc.reference.at(k * self.sc.period_s)
            step = self.controller.step(state.vector(), r, state.airspeed_ftps)
            cmd = ActuatorCommand(state.time_usec, **step.commands)
            payload = messages.encode_actuators(self.bus.codec, cmd, self.lockstep)
            self.bus.put(keys.actuators(self.vid), payload)
            self._publish_status(state, r, step, cmd)
            self.last_time_usec, self.last_payload = state.time_usec, payload
            if self._final_usec is not None and state.time_usec >= self._final_usec:
                self.finished.set()

    def _publish_status(self, state, r, step, cmd) -> None:
        status = {"m2": step.mrac.m2, "epsilon_norm": float(np.linalg.norm(step.mrac.epsilon)),
                  "epsilon_over_m": float(np.linalg.norm(step.mrac.epsilon) / np.sqrt(step.mrac.m2)),
                  "elevator_deg": cmd.elevator_deg, "aileron_deg": cmd.aileron_deg, "rudder_deg": cmd.rudder_deg,
                  "throttle_frac": cmd.throttle_frac, "saturated_samples": self.controller.saturated_samples,
                  "channels": len(r), "adapting": float(self.controller.mrac.adapt),
                  **self.controller.parameter_norms()}
        for i in range(len(r)):
            status.update({f"r{i + 1}_rad": r[i], f"ym{i + 1}_rad": step.ym[i], f"y{i + 1}_rad": step.y[i],
                           f"e{i + 1}_rad": step.mrac.e[i]})
        self.bus.put(keys.fcc_status(self.vid), FCC_STATUS.encode(self.bus.codec, state.time_usec, status))
