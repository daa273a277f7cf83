"""Copy a campaign's generated report into docs/results/: report.md, report.json and the plots
they show (not the recordings, logs and telemetry of the run folder). Nothing is edited: the
report already says which command and commit made it.

    .venv/bin/ftc campaign run campaigns/example.toml --out runs/example
    .venv/bin/python tools/publish_campaign.py runs/example docs/results/campaigns/example
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
from pathlib import Path


def publish(run_dir: Path, dest: Path) -> list[Path]:
    """The files copied (into dest, replacing what was there)."""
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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, help="the campaign's --out folder")
    parser.add_argument("dest", type=Path, help="where under docs/results/ (replaced)")
    args = parser.parse_args(argv)
    for path in publish(args.run_dir, args.dest):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
