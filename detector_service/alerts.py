"""Alert rate limiting (pure): a flapping residual cannot flood the bus.

At most `max_alerts` decision alerts per `window_s` of flight time. A decision change that comes
while that budget is spent waits; when the budget frees up the latest waiting decision goes out,
unless the decision has meanwhile returned to the one last published (a flap the operator never
needed to see). Every change that does not go out is counted in `suppressed`.
"""

from __future__ import annotations

from collections import deque


class AlertRateLimiter:
    def __init__(self, initial_status, max_alerts: int = 3, window_s: float = 10.0):
        if max_alerts < 1 or not window_s > 0:
            raise ValueError(f"alert rate limit needs max_alerts >= 1 and window_s > 0, got {max_alerts}, {window_s}")
        self.max_alerts, self.window_s = max_alerts, window_s
        self._sent: deque[float] = deque()          # flight times of the alerts that went out
        self._published_status = initial_status     # what the operator believes
        self._waiting: tuple | None = None          # (status, item) not yet out
        self.suppressed = 0

    def offer(self, status, item) -> None:
        """A decision change: its status, and what the caller needs to publish it."""
        if self._waiting is not None:
            self.suppressed += 1                    # overtaken before it went out
        self._waiting = (status, item)

    def due(self, t_s: float):
        """The item to publish at flight time t_s, or None; what it returns counts as sent."""
        while self._sent and self._sent[0] <= t_s - self.window_s:
            self._sent.popleft()
        if self._waiting is None:
            return None
        status, item = self._waiting
        if status == self._published_status:        # a flap that came back: nothing new to say
            self._waiting = None
            self.suppressed += 1
            return None
        if len(self._sent) >= self.max_alerts:
            return None
        self._waiting = None
        self._sent.append(t_s)
        self._published_status = status
        return item


def damage_text(t_s: float, onset_s: float, failed_servos) -> tuple[bool, str]:
    """(structural?, STATUSTEXT) of a damage decision. With surfaces isolated as failed, the coupling
    the healthy (block-decoupled) model cannot explain is what a surface stuck off its command on one
    side produces too: the alert says so instead of declaring structural damage."""
    if failed_servos:
        return False, f"COUPLING t={t_s:.2f}s: failed {','.join(sorted(failed_servos))}, not damage"
    return True, f"DAMAGE detected t={t_s:.2f}s onset~{onset_s:.2f}s"
