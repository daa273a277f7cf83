"""Campaign throughput: the same campaign flown one scenario at a time and N at a time, in one run.

Reports the wall time of each and the speed-up (sequential wall / parallel wall), and checks the
numbers are the same both ways (report.json metrics). Default campaign: campaigns/example.toml.

    .venv/bin/python bench/bench_campaign.py [--campaign FILE] [--parallel 1 2 3] [--quick]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def fly(campaign: Path, parallel: int, out: Path) -> dict:
    start = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "ftc_stack.cli", "campaign", "run", str(campaign), "--out", str(out),
                           "--parallel", str(parallel), "--no-progress"], capture_output=True, text=True, cwd=ROOT)
    wall = time.monotonic() - start
    report = json.loads((out / "report.json").read_text())
    measured = json.dumps([{k: s.get(k) for k in ("name", "metrics", "expectations")} for s in report["scenarios"]],
                          sort_keys=True)
    return {"parallel": parallel, "wall_s": wall, "exit_code": proc.returncode, "measured": measured,
            "scenarios": len(report["scenarios"])}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--campaign", default=str(ROOT / "campaigns" / "example.toml"))
    parser.add_argument("--parallel", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--quick", action="store_true", help="a tiny campaign, parallel 1 and 2 (smoke test)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        campaign, levels = Path(args.campaign), args.parallel
        if args.quick:
            campaign, levels = Path(tmp) / "quick.toml", [1, 2]
            campaign.write_text(_QUICK)
        runs = [fly(campaign, p, Path(tmp) / f"p{p}") for p in levels]
    base = runs[0]["wall_s"]
    result = {"campaign": str(campaign if not args.quick else "quick"), "scenarios": runs[0]["scenarios"],
              "runs": [{k: r[k] for k in ("parallel", "wall_s", "exit_code")} | {"speed_up": base / r["wall_s"]}
                       for r in runs],
              "same_numbers": len({r["measured"] for r in runs}) == 1}
    print(json.dumps(result, indent=1))


_QUICK = """
[campaign]
name = "quick"
[defaults]
model = "linear"
period_s = 0.02
duration_s = 4.0
[defaults.detector.damage]
healthy_threshold = 0.0046
damaged_threshold = 0.05
[[scenarios]]
name = "a"
[[scenarios]]
name = "b"
"""

if __name__ == "__main__":
    main()
