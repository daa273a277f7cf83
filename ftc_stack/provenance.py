"""What made a result: the command line, the commit (with "-dirty" when the tree has changes outside
docs/results) and the date, written into every benchmark result and campaign report."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def commit() -> str:
    """The short commit of the checkout, "-dirty" with uncommitted changes to anything but the results
    themselves (a run of several benchmarks writes them one after the other); "" outside a git
    checkout (an installed package)."""
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short=7", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
    if not head:
        return ""
    changed = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no", "--", ".",
                              ":(exclude)docs/results"], capture_output=True, text=True).stdout.strip()
    return head + ("-dirty" if changed else "")


def made_by(command: str) -> dict:
    return {"command": command, "commit": commit(), "date": time.strftime("%Y-%m-%d")}
