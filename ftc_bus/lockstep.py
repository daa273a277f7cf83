"""A vehicle's run as every service sees it (RunConfig), the lockstep protocol's settings
(LockstepConfig), and the bookkeeping shared by the participants that must see every sample."""

from __future__ import annotations

from dataclasses import dataclass

from ftc_bus.ranges import AtLeastOne, NonNegative, Positive

CLOCKS = ("lockstep", "realtime")
LOCKSTEP_PARTICIPANTS = ("detector", "ground_station")
# A granting participant (the campaign runner) says how far the plant may go instead of what it has
# seen: its credit window is 0, so it can hold the plant at a sample boundary to inject a fault.
GRANTING_PARTICIPANTS = ("campaign",)
KNOWN_PARTICIPANTS = LOCKSTEP_PARTICIPANTS + GRANTING_PARTICIPANTS


@dataclass(frozen=True)
class RunConfig:
    """One vehicle's run: its name, MAVLink system id, sampling period T, length and clock
    ("lockstep": the plant waits for its participants; "realtime": it keeps the wall clock)."""

    name: str
    vehicle_id: int
    period_s: float
    duration_s: float
    clock: str = "lockstep"

    @property
    def samples(self) -> int:
        return int(round(self.duration_s / self.period_s))

    @property
    def period_usec(self) -> int:
        return int(round(self.period_s * 1e6))


@dataclass(frozen=True)
class LockstepConfig:
    participants: tuple[str, ...] = LOCKSTEP_PARTICIPANTS
    credit_window_samples: AtLeastOne = 50  # for the acknowledging participants; granting ones use 0
    timeout_s: Positive = 5.0
    safe_hold_max_s: NonNegative = 60.0   # FCC lost: trim surfaces this long at most (0: abort instead)

    def window_samples(self, participant: str) -> int:
        return 0 if participant in GRANTING_PARTICIPANTS else self.credit_window_samples


class SampleTracker:
    """Counts the samples received and the ones missed (gaps in time_usec = k·T)."""

    def __init__(self, period_usec: int):
        self.period_usec = period_usec
        self.newest_usec = -1
        self.received = 0
        self.missed = 0

    def observe(self, time_usec: int) -> int | None:
        """Record a sample: the number of samples missed just before it (0 normally), or None for a
        stale or repeated sample (not counted)."""
        if time_usec <= self.newest_usec:
            return None
        gap = 0 if self.newest_usec < 0 else (time_usec - self.newest_usec) // self.period_usec - 1
        self.newest_usec = time_usec
        self.received += 1
        self.missed += gap
        return gap

    @staticmethod
    def loss_text(missed: int, time_usec: int) -> str:
        return f"LOCKSTEP: {missed} samples lost before t={time_usec / 1e6:.2f}s"
