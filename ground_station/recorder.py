"""Telemetry buffer and its Rerun sink.

Every sample's signals are buffered as columns and sent with `send_columns` in blocks (a per-
sample `rr.log` per signal was the lockstep bottleneck when measured on this stack). Angles are
shown in degrees. Entity paths: vehicle/<vid>/<group>/<signal> (dashboard.py lays them out);
timelines "sim_time" (the sample's time on the bus) and "wall_time" (when it was received).
The aircraft's attitude goes to vehicle/<vid>/pose/aircraft as a Transform3D per sample, the path
flown to vehicle/<vid>/path as one line strip (positions every PATH_EVERY_S of sim time).
"""

from __future__ import annotations

import math
import time
from collections import defaultdict

import numpy as np
import rerun as rr

from ftc_bus.messages import euler_to_quaternion

TIMELINE = "sim_time"
WALL_TIMELINE = "wall_time"
PATH_EVERY_S = 1.0
PATH_COLOR = (240, 180, 40)     # the path flown (the web viewer test looks for it)

DEG = math.degrees(1)            # rad -> deg
# (entity under vehicle/<vid>/, source dict key, scale to display unit)
STATE_SERIES = (("outputs/theta_deg", "theta_rad", DEG), ("outputs/psi_deg", "psi_rad", DEG),
                ("attitude/phi_deg", "phi_rad", DEG), ("airspeed_ftps", "airspeed_ftps", 1.0))
# the simulator's truth (SIM_STATE), beside the sensors' view: what a sensor fault hides
TRUTH_SERIES = (("truth/phi_deg", "true_phi_rad", DEG), ("truth/theta_deg", "true_theta_rad", DEG),
                ("truth/psi_deg", "true_psi_rad", DEG), ("truth/p_degps", "true_p_radps", DEG),
                ("truth/q_degps", "true_q_radps", DEG), ("truth/r_degps", "true_r_radps", DEG))
FCC_SERIES = (("outputs/theta_ref_deg", "ym1_rad", DEG), ("outputs/psi_ref_deg", "ym2_rad", DEG),
              ("tracking/e_theta_deg", "e1_rad", DEG), ("tracking/e_psi_deg", "e2_rad", DEG),
              ("surfaces/elevator_deg", "elevator_deg", 1.0), ("surfaces/rudder_deg", "rudder_deg", 1.0),
              ("surfaces/aileron_deg", "aileron_deg", 1.0), ("surfaces/throttle_frac", "throttle_frac", 1.0),
              ("fcc/theta_norm", "theta_norm", 1.0), ("fcc/psi_norm", "psi_norm", 1.0),
              ("fcc/epsilon_over_m", "epsilon_over_m", 1.0), ("fcc/saturated_samples", "saturated_samples", 1.0))
# the roll channel, when the FCC has one (status field channels = 3)
FCC_ROLL_SERIES = (("outputs/phi_ref_deg", "ym3_rad", DEG), ("tracking/e_phi_deg", "e3_rad", DEG),
                   ("fcc/bank_from_heading_deg", "bank_from_heading_rad", DEG))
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
        self._pending: dict[str, tuple[list, list, list]] = defaultdict(lambda: ([], [], []))
        self.history: dict[str, tuple[list, list]] = defaultdict(lambda: ([], []))
        self._poses: tuple[list, list, list] = ([], [], [])      # sim time, wall time, quaternion xyzw
        self._path: list[list[float]] = []
        self._path_next_s = 0.0

    def add(self, time_s: float, values: dict, series) -> None:
        wall = time.time()
        for entity, key, scale in series:
            if key in values:
                v = float(values[key]) * scale
                pending = self._pending[entity]
                pending[0].append(time_s)
                pending[1].append(wall)
                pending[2].append(v)
                self.history[entity][0].append(time_s)
                self.history[entity][1].append(v)

    def pose(self, time_s: float, phi_rad: float, theta_rad: float, psi_rad: float, ned_ft) -> None:
        """The attitude (Euler angles, 3-2-1) and position (north, east, down, ft) of one sample."""
        w, x, y, z = euler_to_quaternion(phi_rad, theta_rad, psi_rad)
        self._poses[0].append(time_s)
        self._poses[1].append(time.time())
        self._poses[2].append([x, y, z, w])                       # Rerun's quaternions are xyzw
        if time_s >= self._path_next_s and all(math.isfinite(c) for c in ned_ft):
            self._path.append([float(c) for c in ned_ft])
            self._path_next_s = time_s + PATH_EVERY_S

    def alert(self, time_s: float, severity: int, text: str) -> None:
        self.stream.set_time(TIMELINE, duration=time_s)
        self.stream.set_time(WALL_TIMELINE, timestamp=time.time())
        self.stream.log(f"{self.prefix}/alerts", rr.TextLog(text, level=LEVELS.get(severity, "INFO")))

    @staticmethod
    def _indexes(times: list, walls: list) -> list:
        return [rr.TimeColumn(TIMELINE, duration=np.array(times)),
                rr.TimeColumn(WALL_TIMELINE, timestamp=np.array(walls))]

    def flush(self) -> None:
        for entity, (times, walls, values) in self._pending.items():
            if times:
                self.stream.send_columns(f"{self.prefix}/{entity}", indexes=self._indexes(times, walls),
                                         columns=rr.Scalars.columns(scalars=np.array(values)))
        self._pending.clear()
        times, walls, quaternions = self._poses
        if times:
            self.stream.send_columns(f"{self.prefix}/pose/aircraft", indexes=self._indexes(times, walls),
                                     columns=rr.Transform3D.columns(quaternion=np.array(quaternions)))
            if len(self._path) >= 2:
                self.stream.set_time(TIMELINE, duration=times[-1])
                self.stream.set_time(WALL_TIMELINE, timestamp=walls[-1])
                self.stream.log(f"{self.prefix}/path", rr.LineStrips3D([self._path], colors=[PATH_COLOR]))
            self._poses = ([], [], [])

    def arrays(self) -> dict[str, np.ndarray]:
        """Everything recorded, as arrays: '<entity>/t' and '<entity>/v'."""
        out = {}
        for entity, (times, values) in self.history.items():
            out[f"{entity}/t"] = np.array(times)
            out[f"{entity}/v"] = np.array(values)
        return out
