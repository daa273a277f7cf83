#!/usr/bin/env bash
# Set up, then fly the demo: dissertation §7.4.2 case I on the linearized GTM, wing tip lost at 30 s,
# four services as processes over Zenoh. Extra arguments go to `ftc up` (e.g. --viewer).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/ftc up "$@"
