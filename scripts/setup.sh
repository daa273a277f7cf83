#!/usr/bin/env bash
# Create .venv (if missing) and install the project with its test extras. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip >/dev/null
.venv/bin/python -m pip install -q --disable-pip-version-check -e '.[test]'
# the project's bytecode, even where PYTHONDONTWRITEBYTECODE is set: every service process of every
# test imports the same modules (half a second each when compiled from source)
.venv/bin/python -m compileall -q fcc_service plant_service detector_service ftc_bus ftc_aircraft ftc_stack ground_station >/dev/null
# compile the numba kernels (the GTM plant's, the control laws', the detector's, the state
# bundle's) into numba's on-disk cache once, not in every process of every test; side by side
.venv/bin/python -m plant_service.gtm & plant=$!
.venv/bin/python -m detector_service & detector=$!
.venv/bin/python -m ftc_bus & bus=$!
.venv/bin/python -m fcc_service
wait "$plant"
wait "$detector"
wait "$bus"
# MAVProxy for the MAVLink bridge test, headless (link and log modules): without vtk and opencv (650 MB)
.venv/bin/python -m pip install -q --disable-pip-version-check --no-deps 'MAVProxy>=1.8.70,<2'
# Debian's Chromium and ChromeDriver: the ground station's web viewer is tested in headless Chromium
if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
  SUDO=$([ "$(id -u)" = 0 ] && echo "" || echo sudo)
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends chromium chromium-driver >/dev/null
fi
