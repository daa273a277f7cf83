"""Shared by the per-sample cost benchmarks: median and 99th percentile of measured durations."""

import numpy as np


def summary_us(times_s) -> dict:
    """{median_us, p99_us} of durations in seconds, the first tenth (warm-up) left out."""
    us = np.asarray(times_s[len(times_s) // 10:], dtype=float) * 1e6
    return {"median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99))}
