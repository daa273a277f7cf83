"""The documentation: the README is one screen, the generated parts of docs/ are current, every path
it names exists, and nothing refers to files outside the repository."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").rglob("*.md"))]
TOP = ("docs", "plant_service", "fcc_service", "detector_service", "ground_station", "ftc_bus", "ftc_aircraft",
       "ftc_stack", "campaigns", "scripts", "compose", "bench", "tests", "tools")
PATH = re.compile(r"`((?:%s)/[\w./-]*)`" % "|".join(TOP))
GENERATED = ("compose/certs",)          # written by compose/make-certs.sh, never committed
OUTSIDE = re.compile(r"\.\./shared|ALGORITHMS\.md|FEASIBILITY\.md|DESIGN\.md")


def test_the_readme_is_one_screen_and_starts_with_the_two_commands():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 150
    commands = re.findall(r"^bash (scripts/\S+)", text, flags=re.M)
    assert commands[:2] == ["scripts/demo.sh", "scripts/test.sh"]
    assert "bash scripts/test.sh" in (ROOT / ".ci" / "run").read_text()


def test_the_generated_parts_of_docs_are_current():
    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "gen_docs.py"), "--check"], capture_output=True,
                          text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_every_path_the_docs_name_exists():
    missing = [f"{doc.relative_to(ROOT)}: {path}" for doc in DOCS for path in PATH.findall(doc.read_text())
               if path.rstrip("/") not in GENERATED and not (ROOT / path.rstrip("/")).exists()]
    assert not missing, "\n".join(missing)


def test_nothing_refers_to_files_outside_the_repository():
    tracked = subprocess.run(["git", "ls-files"], capture_output=True, text=True, cwd=ROOT).stdout.split()
    suffixes = (".py", ".md", ".toml", ".sh", ".yml", ".json5", ".txt")
    wrong = [name for name in tracked if name.endswith(suffixes) and name != "tests/test_docs.py"
             and not (name.startswith("docs/results/") and not name.endswith(".md"))    # provenance records
             and OUTSIDE.search((ROOT / name).read_text(errors="replace"))]
    assert not wrong, "refer to files outside the repository: " + ", ".join(wrong)


def test_a_published_report_is_the_generated_files_of_a_committed_run(tmp_path):
    """ftc_stack.campaign.publish copies report.md, report.json and the plots the report shows, and
    refuses a report made from uncommitted code; the index lists what is published."""
    from ftc_stack.campaign.publish import index, publish

    run = tmp_path / "run"
    (run / "000-a").mkdir(parents=True)
    (run / "report.md").write_text("# Campaign report\n![a [adaptive]](000-a/plot.png)\n![c](compare-a.png)\n")
    (run / "000-a" / "plot.png").write_bytes(b"png")
    (run / "compare-a.png").write_bytes(b"png")
    (run / "000-a" / "flight.rrd").write_bytes(b"big")
    for commit, refused in (("abc1234-dirty", True), ("", True), ("abc1234", False)):
        (run / "report.json").write_text(json.dumps({"made": {"command": "ftc campaign run x", "commit": commit}}))
        if refused:
            with pytest.raises(SystemExit, match="committed code"):
                publish(run, tmp_path / "dest")
            continue
        copied = publish(run, tmp_path / "dest")
        assert sorted(p.relative_to(tmp_path / "dest").as_posix() for p in copied) == [
            "000-a/plot.png", "compare-a.png", "report.json", "report.md"]
        assert not (tmp_path / "dest" / "000-a" / "flight.rrd").exists()
    (tmp_path / "published" / "t").mkdir(parents=True)
    (tmp_path / "published" / "t" / "report.json").write_text(json.dumps({
        "campaign": "t", "counts": {"passed": 2, "failed": 1}, "timing": {"wall_s": 12.3},
        "made": {"commit": "abc1234", "date": "2026-12-22"}}))
    assert "| [t](t/report.md) | 2 / 3 | 12 | abc1234 | 2026-12-22 |" in index(tmp_path / "published")


def test_compare_reports_sees_a_changed_metric_and_ignores_provenance_and_wall_times(tmp_path):
    """tools/compare_reports.py, the check that a refactoring left every campaign number alone."""
    report = {"made": {"commit": "abc"}, "timing": {"wall_s": 10.0}, "counts": {"passed": 1},
              "scenarios": [{"dir": "000-a", "run": {"wall_s": 3.0, "exit_codes": {"plant": 0}},
                             "metrics": {"tracking_rms_deg": {"theta": 0.25}}}]}
    same = json.loads(json.dumps(report))
    same["made"]["commit"], same["timing"]["wall_s"], same["scenarios"][0]["run"]["wall_s"] = "def", 99.0, 7.0
    changed = json.loads(json.dumps(report))
    changed["scenarios"][0]["metrics"]["tracking_rms_deg"]["theta"] = 0.2500001
    paths = {}
    for name, value in (("old", report), ("same", same), ("changed", changed)):
        paths[name] = tmp_path / f"{name}.json"
        paths[name].write_text(json.dumps(value))

    def compare(a, b):
        return subprocess.run([sys.executable, str(ROOT / "tools" / "compare_reports.py"), str(paths[a]),
                               str(paths[b])], capture_output=True, text=True, timeout=60)
    assert compare("old", "same").returncode == 0
    proc = compare("old", "changed")
    assert proc.returncode == 1 and "scenarios[0].metrics.tracking_rms_deg.theta: 0.25 -> 0.2500001" in proc.stdout
