"""Shared by the benchmarks: median and 99th percentile of measured durations, and the result file
that records the command and commit that made it (docs/results/)."""

import json
import sys
from pathlib import Path

import numpy as np

from ftc_stack import provenance


def summary_us(times_s) -> dict:
    """{median_us, p99_us} of durations in seconds, the first tenth (warm-up) left out."""
    us = np.asarray(times_s[len(times_s) // 10:], dtype=float) * 1e6
    return {"median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99))}


def report(result: dict, path: Path | None) -> None:
    """Print the result as JSON; with a path, also write it there headed by the command line, the
    commit and the date."""
    print(json.dumps(result, indent=1))
    if path is None:
        return
    script = Path(sys.argv[0]).resolve().relative_to(provenance.ROOT)
    made = {**provenance.made_by(" ".join([str(script), *sys.argv[1:]])), **result}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(made, indent=1) + "\n")
