"""Telemetry buffer and its Rerun sink.

Every sample's signals are buffered as columns and sent with `send_columns` in blocks (a per-
sample `rr.log` per signal would be the lockstep bottleneck: DESIGN.md field notes). Angles are
shown in degrees. Entity paths: vehicle/<vid>/<group>/<signal>; timeline "sim_time".
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import rerun as rr

TIMELINE = "sim_time"

# (entity under vehicle/<vid>/, source dict key, scale to display unit)
STATE_SERIES = (("outputs/theta_deg", "theta_rad", math.degrees(1)), ("outputs/psi_deg", "psi_rad", math.degrees(1)),
                ("attitude/phi_deg", "phi_rad", math.degrees(1)), ("airspeed_ftps", "airspeed_ftps", 1.0))
FCC_SERIES = (("outputs/theta_ref_deg", "ym1_rad", math.degrees(1)), ("outputs/psi_ref_deg", "ym2_rad", math.degrees(1)),
              ("tracking/e_theta_deg", "e1_rad", math.degrees(1)), ("tracking/e_psi_deg", "e2_rad", math.degrees(1)),
              ("surfaces/elevator_deg", "elevator_deg", 1.0), ("surfaces/rudder_deg", "rudder_deg", 1.0),
              ("surfaces/aileron_deg", "aileron_deg", 1.0), ("surfaces/throttle_frac", "throttle_frac", 1.0),
              ("fcc/theta_norm", "theta_norm", 1.0), ("fcc/psi_norm", "psi_norm", 1.0),
              ("fcc/epsilon_over_m", "epsilon_over_m", 1.0), ("fcc/saturated_samples", "saturated_samples", 1.0))
# the roll channel, when the FCC has one (status field channels = 3)
FCC_ROLL_SERIES = (("outputs/phi_ref_deg", "ym3_rad", math.degrees(1)), ("tracking/e_phi_deg", "e3_rad", math.degrees(1)))
DETECTOR_SERIES = (("detector/healthy_statistic", "healthy_statistic", 1.0),
                   ("detector/damaged_statistic", "damaged_statistic", 1.0),
                   ("detector/healthy_threshold", "healthy_threshold", 1.0),
                   ("detector/damaged_threshold", "damaged_threshold", 1.0),
                   ("detector/healthy_residual_norm", "healthy_residual_norm", 1.0),
                   ("detector/damaged_residual_norm", "damaged_residual_norm", 1.0))

LEVELS = {0: "CRITICAL", 1: "CRITICAL", 2: "CRITICAL", 3: "ERROR", 4: "WARN", 5: "INFO", 6: "INFO", 7: "DEBUG"}


class Recorder:
    """Columns per entity path; `flush()` sends what is pending to the recording stream."""

    def __init__(self, stream: rr.RecordingStream, vehicle_id: int):
        self.stream = stream
        self.prefix = f"vehicle/{vehicle_id}"
        self._pending: dict[str, tuple[list, list]] = defaultdict(lambda: ([], []))
        self.history: dict[str, tuple[list, list]] = defaultdict(lambda: ([], []))

    def add(self, time_s: float, values: dict, series) -> None:
        for entity, key, scale in series:
            if key in values:
                v = float(values[key]) * scale
                for store in (self._pending[entity], self.history[entity]):
                    store[0].append(time_s)
                    store[1].append(v)

    def alert(self, time_s: float, severity: int, text: str) -> None:
        self.stream.set_time(TIMELINE, duration=time_s)
        self.stream.log(f"{self.prefix}/alerts", rr.TextLog(text, level=LEVELS.get(severity, "INFO")))

    def flush(self) -> None:
        for entity, (times, values) in self._pending.items():
            if times:
                self.stream.send_columns(f"{self.prefix}/{entity}",
                                         indexes=[rr.TimeColumn(TIMELINE, duration=np.array(times))],
                                         columns=rr.Scalars.columns(scalars=np.array(values)))
        self._pending.clear()

    def arrays(self) -> dict[str, np.ndarray]:
        """Everything recorded, as arrays: '<entity>/t' and '<entity>/v'."""
        out = {}
        for entity, (times, values) in self.history.items():
            out[f"{entity}/t"] = np.array(times)
            out[f"{entity}/v"] = np.array(values)
        return out
