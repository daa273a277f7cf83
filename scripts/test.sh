#!/usr/bin/env bash
# Set up, then run the whole test suite (unit and multi-process integration tests).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# lint and type check (configured in pyproject.toml): seconds, and a failure stops the run early
.venv/bin/ruff check .
.venv/bin/mypy
# on every core (at most 4 workers: each system test starts a stack of its own processes)
exec .venv/bin/python -m pytest -q -p no:cacheprovider -n auto --maxprocesses 4 --dist loadgroup --durations=40 "$@"
