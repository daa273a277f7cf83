"""Property-based fuzzing at volume: every decoder and command handler target of
tests/fuzz_targets.py with 100k generated inputs each (the test suite runs a few hundred).

Prints one JSON object: per target the cases run, the wall time, inputs per second, and the
failure (hypothesis's shrunk example, or null). Exit code 1 when any target failed.

    .venv/bin/python bench/fuzz.py [--cases N] [--only TARGET ...] [--quick]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests import fuzz_targets  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=100_000)
    parser.add_argument("--only", nargs="*", default=None, choices=sorted(fuzz_targets.TARGETS))
    parser.add_argument("--quick", action="store_true", help="200 cases each (smoke test)")
    args = parser.parse_args()
    cases = 200 if args.quick else args.cases
    result = {}
    try:
        for name in args.only or sorted(fuzz_targets.TARGETS):
            start = time.perf_counter()
            failure = None
            try:
                fuzz_targets.run(name, cases)
            except Exception as exc:          # hypothesis re-raises the shrunk failing example
                failure = f"{type(exc).__name__}: {exc}"
            wall = time.perf_counter() - start
            result[name] = {"cases": cases, "wall_s": round(wall, 1), "cases_per_s": round(cases / wall),
                            "failure": failure}
            print(f"{name}: {cases} cases in {wall:.1f} s{'' if failure is None else ' FAILED'}", file=sys.stderr)
    finally:
        fuzz_targets.close_nodes()
    print(json.dumps(result, indent=1))
    return 1 if any(r["failure"] for r in result.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
