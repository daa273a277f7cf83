"""FCC node: answers every state sample with an actuator command, computed in the subscriber's
callback (the lockstep critical path), then publishes its status (reference, error, parameters)."""

from __future__ import annotations

import logging
import threading

import numpy as np

from fcc_service.mrac import DiscreteMRAC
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
        self.x0 = np.array(op["x0"])
        self.u0 = np.array(op["u0"])
        self.input_names = tuple(op["input_names"])
        self.trim_command = dict(op.get("trim_command", {}))   # inputs the FCC does not adapt stay at trim
        limits = op["design"].get("surface_limits_deg", {})
        self.lower = np.array([limits.get(n, [-np.inf, np.inf])[0] for n in self.input_names])
        self.upper = np.array([limits.get(n, [-np.inf, np.inf])[1] for n in self.input_names])
        self.mrac = DiscreteMRAC(op["A"], op["B"], op["C"], op["design"]["kp_leading_minor_signs"], scenario.fcc)
        self.C = np.array(op["C"])
        self.last_time_usec = -1
        self.last_payload = b""
        self.samples_missed = 0
        self.saturated_samples = 0
        self.finished = threading.Event()        # the run ended and its last sample was answered
        self.run_ended = threading.Event()       # the plant said FINISHED or ABORTED
        self._final_usec: int | None = None
        self.lockstep = scenario.clock == "lockstep"
        self._lock = threading.Lock()
        bus.subscribe(keys.state(self.vid), self._on_state)
        bus.subscribe(keys.run_status(self.vid), self._on_run_status)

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
            dx = state.vector() - self.x0
            r = self.sc.reference.at(k * self.sc.period_s)
            step = self.mrac.step(dx, r)
            u = self.u0 + step.du
            u_sent = np.clip(u, self.lower, self.upper)
            saturated = bool(np.any(u_sent != u))
            self.saturated_samples += saturated
            cmd = ActuatorCommand(state.time_usec, **{**self.trim_command,
                                                      **dict(zip(self.input_names, map(float, u_sent)))})
            payload = messages.encode_actuators(self.bus.codec, cmd, self.lockstep)
            self.bus.put(keys.actuators(self.vid), payload)
            self._publish_status(state, r, step, cmd)
            self.last_time_usec, self.last_payload = state.time_usec, payload
            if self._final_usec is not None and state.time_usec >= self._final_usec:
                self.finished.set()

    def _publish_status(self, state, r, step, cmd) -> None:
        y0 = self.C @ self.x0
        ym_abs = y0 + step.ym
        y_abs = self.C @ state.vector()
        status = {"r1_rad": r[0], "r2_rad": r[1], "ym1_rad": ym_abs[0], "ym2_rad": ym_abs[1],
                  "y1_rad": y_abs[0], "y2_rad": y_abs[1], "e1_rad": step.e[0], "e2_rad": step.e[1],
                  "m2": step.m2, "epsilon_norm": float(np.linalg.norm(step.epsilon)),
                  "elevator_deg": cmd.elevator_deg, "rudder_deg": cmd.rudder_deg,
                  "saturated_samples": self.saturated_samples, **self.mrac.parameter_norms()}
        self.bus.put(keys.fcc_status(self.vid), FCC_STATUS.encode(self.bus.codec, state.time_usec, status))
