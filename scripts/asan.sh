#!/usr/bin/env bash
# AddressSanitizer + UndefinedBehaviorSanitizer build (the asan preset, gcc) and the part of the
# test suite that fits CI's budget: every test except the heaviest (lab tests with genesis,
# sweeps, and the five that take over a minute under ASan), about 6 minutes of test time, 3 on
# 2 cores. `scripts/asan.sh all` runs every test (about 20 minutes on 2 cores). docs/fuzzing.md.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
jobs=$(nproc 2>/dev/null || echo 2)
cmake --preset asan >/dev/null
cmake --build build-asan -j"$jobs"
heavy="SpringNetwork.BulkBinder|SpringNetwork.OneAndTwo|SpringNetwork.Lode|Checkpoint.ARestoredRock|Checkpoint.ASpringNetworkTest"
heavy+="|Checkpoint.AKilled|BondedMaterial.OneAndTwo|Compression|Diametral|Tension|LabTest|StrengthEnvelope.ASweep|MaterialGenesis|Sweep"
exclude=()
[ "${1:-}" = all ] || exclude=(-E "$heavy")
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build-asan --output-on-failure -j"$jobs" --timeout 600 "${exclude[@]}"
