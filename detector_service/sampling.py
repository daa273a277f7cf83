"""Seconds to samples, as every detector counts them (pure)."""


def samples(seconds: float, period_s: float) -> int:
    """A window or a persistence time in samples: at least one."""
    return max(1, int(round(seconds / period_s)))


def settle_samples(seconds: float, period_s: float) -> int:
    """A settling time in samples: zero allowed (decide from the first sample)."""
    return int(round(seconds / period_s))
