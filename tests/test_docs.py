"""The documentation: the README is one screen, the generated parts of docs/ are current, every path
it names exists, and nothing refers to files outside the repository."""

import re
import subprocess
import sys
from pathlib import Path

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
