"""Compare two campaign reports (report.json) on what the flights measured, not on when, where or
how fast they were flown: every metric, expectation, injection, comparison and count must be equal.

    .venv/bin/python tools/compare_reports.py OLD/report.json NEW/report.json

Left out: the provenance (`made`, `file`), the wall times (`timing`, each run's `wall_s`) and the
scenario folders (`dir`). Prints each difference by its path in the report; exit 0 when there is
none, 1 when there is one. A refactoring that must not change behaviour is checked with it."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

IGNORED = {"made", "file", "timing", "wall_s", "dir"}


def differences(old, new, path: str = "") -> list[str]:
    """Each path (`scenarios[2].metrics.tracking_rms_deg.theta`) where old and new differ."""
    if isinstance(old, dict) and isinstance(new, dict):
        keys = (set(old) | set(new)) - IGNORED
        return [d for k in sorted(keys) for d in differences(old.get(k), new.get(k), f"{path}.{k}" if path else k)]
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        return [d for i, (a, b) in enumerate(zip(old, new)) for d in differences(a, b, f"{path}[{i}]")]
    return [] if old == new else [f"{path}: {old!r} -> {new!r}"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path)
    parser.add_argument("new", type=Path)
    args = parser.parse_args(argv)
    old, new = (json.loads(p.read_text()) for p in (args.old, args.new))
    found = differences(old, new)
    for line in found:
        print(line)
    scenarios = len(new.get("scenarios", []))
    print(f"{args.old} vs {args.new}: {scenarios} scenarios, "
          f"{'identical' if not found else f'{len(found)} differences'}")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
