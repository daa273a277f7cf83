#!/usr/bin/env bash
# Set up, then run the whole test suite (unit and multi-process integration tests).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/python -m pytest -q -p no:cacheprovider --durations=40 "$@"
