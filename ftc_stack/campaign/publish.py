"""Fly every shipped campaign and publish the reports into docs/results/campaigns/ (issue: the
stack's results are these runs, never hand-copied).

    ftc campaign run-all [--parallel N] [--only example,fcc_flight] [--publish]

Each campaign is flown by `ftc campaign run` into runs/all-<time>/<name>/; with --publish, its
report.md, report.json and the plots the report shows are copied into
docs/results/campaigns/<name>/ (not the recordings, logs and telemetry), and
docs/results/campaigns/index.md lists every published campaign: passed/total, wall time, commit.
A report made from uncommitted code is not published.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

from ftc_stack import provenance

CAMPAIGNS = provenance.ROOT / "campaigns"
RESULTS = provenance.ROOT / "docs" / "results" / "campaigns"


def publish(run_dir: Path, dest: Path) -> list[Path]:
    """Copy a committed run's report and the plots it shows into dest (replaced); the files copied."""
    report = run_dir / "report.md"
    if not report.exists() or not (run_dir / "report.json").exists():
        raise SystemExit(f"{run_dir}: no report.md and report.json (is it a campaign's --out folder?)")
    made = json.loads((run_dir / "report.json").read_text()).get("made", {})
    if not made.get("commit") or made["commit"].endswith("-dirty"):
        raise SystemExit(f"{run_dir}: made at commit {made.get('commit')!r}: publish reports of committed code only")
    images = re.findall(r"\]\(([^)\s]+\.png)\)", report.read_text())          # ![alt](file.png), alt may hold [ ]
    if dest.exists():
        shutil.rmtree(dest)
    copied = []
    for name in ["report.md", "report.json", *images]:
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(run_dir / name, target)
        copied.append(target)
    return copied


def index(results: Path = RESULTS) -> str:
    """The index table of every published campaign report under results."""
    rows = ["# Campaign results", "",
            "Every shipped campaign as last flown by `ftc campaign run-all --publish` (per campaign: the",
            "command and commit in its report).", "",
            "| campaign | passed / total | wall time [s] | commit | date |", "|---|---|---|---|---|"]
    for path in sorted(results.glob("*/report.json")):
        r = json.loads(path.read_text())
        made, counts = r.get("made", {}), r["counts"]
        total = sum(counts.values())
        rows.append(f"| [{r['campaign']}]({path.parent.name}/report.md) | {counts.get('passed', 0)} / {total} "
                    f"| {r['timing']['wall_s']:.0f} | {made.get('commit', '')} | {made.get('date', '')} |")
    return "\n".join(rows) + "\n"


def run_all(names: list[str] | None, parallel: int | None, publish_results: bool, echo=print) -> int:
    """Fly the campaigns (all of campaigns/*.toml, or the named ones) one after the other; 0 when every
    one passed."""
    files = sorted(CAMPAIGNS.glob("*.toml"))
    if names:
        unknown = set(names) - {f.stem for f in files}
        if unknown:
            echo(f"ftc campaign run-all: unknown campaigns {sorted(unknown)}; known: {[f.stem for f in files]}")
            return 2
        files = [f for f in files if f.stem in names]
    out = Path("runs") / f"all-{time.strftime('%Y%m%d-%H%M%S')}"
    failed = []
    for f in files:
        cmd = [sys.executable, "-m", "ftc_stack.cli", "campaign", "run", str(f.relative_to(provenance.ROOT)),
               "--out", str(out / f.stem), "--no-progress"] + (["--parallel", str(parallel)] if parallel else [])
        echo(f"ftc campaign run-all: {f.stem} ...")
        code = subprocess.run(cmd, cwd=provenance.ROOT, stdout=subprocess.DEVNULL).returncode
        echo(f"ftc campaign run-all: {f.stem}: {'passed' if code == 0 else f'exit {code}'}")
        if code:
            failed.append(f.stem)
        if publish_results and (provenance.ROOT / out / f.stem / "report.json").exists():
            publish(provenance.ROOT / out / f.stem, RESULTS / f.stem)
            (RESULTS / "index.md").write_text(index())
    echo(f"ftc campaign run-all: {len(files) - len(failed)} of {len(files)} campaigns passed"
         + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0
