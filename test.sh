#!/usr/bin/env bash
# Builds grainlab (Release) and runs every test through CTest. Exit status non-zero on any failure.
# Installs missing Debian packages first (needs root or sudo on a fresh machine), Chromium too.
set -euo pipefail
cd "$(dirname "$0")"
./scripts/install-deps.sh
# Headless Chromium for the report's browser test (tests/report_browser_test.cpp skips without it).
./scripts/install-deps.sh chromium || echo "grainlab: chromium could not be installed: the browser test of report.html will skip" >&2
jobs=$(nproc 2>/dev/null || echo 2)
cmake --preset release >/dev/null
cmake --build build -j"$jobs"
ctest --test-dir build --output-on-failure -j"$jobs" "$@"
