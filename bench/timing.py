"""Shared by the benchmarks: median and 99th percentile of measured durations, and the result file
that records the command and commit that made it (docs/results/)."""

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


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
    root = Path(__file__).resolve().parents[1]
    commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=7", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    # dirty: uncommitted changes to anything but the results themselves (a run of several
    # benchmarks writes them one after the other)
    changed = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no", "--", ".",
                              ":(exclude)docs/results"], capture_output=True, text=True).stdout.strip()
    commit += "-dirty" if changed else ""
    script = Path(sys.argv[0]).resolve().relative_to(root)
    made = {"command": " ".join([str(script), *sys.argv[1:]]), "commit": commit, "date": time.strftime("%Y-%m-%d"),
            **result}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(made, indent=1) + "\n")
