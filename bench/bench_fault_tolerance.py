"""How fast a lost FCC is noticed: SIGKILL the FCC mid-flight (linear demo model, lockstep) and
measure the wall time from just before the kill to the ground station's FCC LOST alert, and the
samples between the FCC's last answer and the first sample of the plant's safe hold; N kills.

    .venv/bin/python bench/bench_fault_tolerance.py [--kills 5] [--quick]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from ftc_stack.launcher import Stack  # noqa: E402
from tests.test_fcc_operator import SCENARIO, Operator  # noqa: E402


def one_kill(tmp: Path) -> dict:
    path = tmp / "flight.toml"
    path.write_text(SCENARIO.replace("duration_s = 40.0", "duration_s = 14.0"))
    stack, op = Stack(str(path), tmp / "run", fcc_checkpoint=True), None
    try:
        stack.start()
        op = Operator(stack.hub)
        op.wait_for(lambda o: o.status.get("t", 0) >= 5.0, "5 s of flight")
        t_kill = time.time()
        stack.kill("fcc")
        time.sleep(0.5)
        stack.resume_fcc()
        stack.wait(timeout_s=120)
    finally:
        if op is not None:
            op.close()
        stack.stop()
    summary = json.loads((tmp / "run" / "summary.json").read_text())
    lost = next(i for i, a in enumerate(summary["alerts"]) if a["text"].startswith("FCC LOST"))
    stats = json.loads((tmp / "run" / "plant.log").read_text().split("run stats ", 1)[1].splitlines()[0])
    return {"alert_after_kill_ms": round(1000 * (summary["alerts_received_unix_s"][lost] - t_kill), 1),
            "hold_samples_after_last_answer": stats["safe_holds"][0]["samples_after_last_answer"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="one kill (smoke test)")
    args = parser.parse_args()
    runs = []
    for _ in range(1 if args.quick else args.kills):
        with tempfile.TemporaryDirectory() as tmp:
            runs.append(one_kill(Path(tmp)))
    ms = [r["alert_after_kill_ms"] for r in runs]
    print(json.dumps({"kills": len(runs), "alert_after_kill_ms": {"min": min(ms), "max": max(ms)},
                      "goal_ms": 1000, "runs": runs}, indent=1))


if __name__ == "__main__":
    main()
