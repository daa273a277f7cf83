"""Lockstep bookkeeping shared by the participants that must see every sample."""

from __future__ import annotations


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
