#!/usr/bin/env bash
# Installs what is missing (Debian packages), builds grainlab in Release, runs the default scenario
# (the SS_ContactBonded unconfined compression test, genesis included; or the scenario given as
# the first argument) and prints where its results are.
set -euo pipefail
cd "$(dirname "$0")"
./scripts/install-deps.sh
jobs=$(nproc 2>/dev/null || echo 2)
cmake --preset release >/dev/null
cmake --build build -j"$jobs" --target grainlab
scenario=${1:-examples/rock/ss_contactbonded_ucs.toml}
name=$(basename "$scenario" .toml)
out="runs/$name"
build/grainlab run "$scenario" --out "$out"
echo "grainlab: results in $out (summary.json, history.csv, breaks.csv, snapshots/series.pvd, report.html)"
echo "grainlab: report: $(pwd)/$out/report.html"
