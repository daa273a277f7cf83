"""The fault manager: the one owner of the plant's fault state.

Every way of changing a fault (a schedule in the scenario, a bus command) goes through here, and
the model reads only `active_damage`. Changes take effect at a sample boundary, so a lockstep run
is deterministic whatever the wall-clock timing of a command. As in PX4's failure-injection
manager, the active fault set is republished only when it changes (`changed` flag).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

log = logging.getLogger(__name__)

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3


@dataclass(order=True)
class ScheduledDamage:
    time_usec: int
    case: int = field(compare=False)


class FaultManager:
    def __init__(self, damage_cases: dict[int, str], schedule: list[ScheduledDamage] | None = None):
        self.damage_cases = dict(damage_cases)
        self.active_damage = 0
        self.history: list[tuple[int, int]] = []   # (time_usec, case) of every change
        self._schedule = sorted(schedule or [])
        self._pending: list[int] = []
        for item in self._schedule:
            if item.case != 0 and item.case not in self.damage_cases:
                raise ValueError(f"scheduled damage case {item.case} is not supported by this model; "
                                 f"known cases: {sorted(self.damage_cases)}")

    def request_damage(self, case: int) -> int:
        """A bus command: queue the change for the next sample boundary. Returns a MAV_RESULT."""
        if case != 0 and case not in self.damage_cases:
            log.warning("damage case %s requested but not supported (known %s)", case, sorted(self.damage_cases))
            return MAV_RESULT_UNSUPPORTED
        self._pending.append(case)
        return MAV_RESULT_ACCEPTED

    def at_sample(self, time_usec: int) -> bool:
        """Apply what is due at this sample boundary; True if the active fault set changed."""
        before = self.active_damage
        while self._schedule and self._schedule[0].time_usec <= time_usec:
            self.active_damage = self._schedule.pop(0).case
        while self._pending:
            self.active_damage = self._pending.pop(0)
        if self.active_damage != before:
            self.history.append((time_usec, self.active_damage))
            log.info("t=%.3f s: damage case %s -> %s", time_usec / 1e6, before, self.active_damage)
            return True
        return False
